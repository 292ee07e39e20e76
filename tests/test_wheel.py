"""A non-editable wheel carries the Hydra configs: peach-data --help works from it."""

import site
import subprocess
import sys
import sysconfig
from pathlib import Path

from conftest import ROOT


def test_wheel_install_finds_configs(tmp_path):
    wheels = tmp_path / "wheels"
    subprocess.run(
        [
            sys.executable,
            "-m",
            "pip",
            "wheel",
            "--no-deps",
            "--no-build-isolation",
            "-q",
            "-w",
            str(wheels),
            str(ROOT),
        ],
        check=True,
        capture_output=True,
    )
    (wheel,) = wheels.glob("peach-*.whl")
    venv = tmp_path / "venv"
    subprocess.run([sys.executable, "-m", "venv", str(venv)], check=True)
    py = venv / "bin" / "python"
    subprocess.run(
        [str(py), "-m", "pip", "install", "-q", "--no-deps", "--no-index", str(wheel)],
        check=True,
        capture_output=True,
    )
    # dependencies come from this environment, peach itself only from the wheel
    purelib = subprocess.run(
        [str(py), "-c", "import sysconfig; print(sysconfig.get_paths()['purelib'])"],
        check=True,
        capture_output=True,
        text=True,
    ).stdout.strip()
    here = sysconfig.get_paths()["purelib"]
    assert here in site.getsitepackages() or Path(here).exists()
    (Path(purelib) / "peach_deps.pth").write_text(here + "\n")
    cwd = tmp_path / "elsewhere"
    cwd.mkdir()
    where = subprocess.run(
        [
            str(py),
            "-c",
            "import peach, peach.paths as p; print(peach.__file__); print(p.conf_dir())",
        ],
        cwd=cwd,
        check=True,
        capture_output=True,
        text=True,
    ).stdout.split()
    assert all(str(venv) in w for w in where), where
    assert (Path(where[1]) / "train.yaml").exists()
    out = subprocess.run(
        [str(venv / "bin" / "peach-data"), "--help"],
        cwd=cwd,
        check=True,
        capture_output=True,
        text=True,
    ).stdout
    assert "peach-data scene=<name>" in out and "deforming_block" in out
