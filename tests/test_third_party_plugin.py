"""The template plugin package installs into a fresh environment and trains by name, with no
YAML: ``peach-train encoder=mean_points``. Its code is the one docs/plugins.md shows."""

import json
import subprocess
import sys
import sysconfig

from conftest import ROOT

TEMPLATE = ROOT / "plugins" / "peach_plugin_template"


def test_docs_show_the_template_code():
    code = (TEMPLATE / "src" / "peach_plugin_template" / "encoder.py").read_text()
    assert f"```python\n{code}```" in (ROOT / "docs" / "plugins.md").read_text()


def test_template_installs_and_trains(tiny_data, tmp_path):
    venv = tmp_path / "venv"
    subprocess.run([sys.executable, "-m", "venv", str(venv)], check=True)
    py = str(venv / "bin" / "python")
    purelib = subprocess.run(
        [py, "-c", "import sysconfig; print(sysconfig.get_paths()['purelib'])"],
        check=True,
        capture_output=True,
        text=True,
    ).stdout.strip()
    # peach and its dependencies come from this environment; the template is pip-installed
    here = sysconfig.get_paths()["purelib"]
    (tmp_path / "venv" / purelib.split(str(venv) + "/", 1)[1] / "peach_env.pth").write_text(
        f"{here}\n{ROOT}\n{ROOT / 'plugins'}\n"
    )
    p = subprocess.run(
        [py, "-m", "pip", "install", "-q", "--no-deps", "--no-build-isolation", str(TEMPLATE)],
        capture_output=True,
        text=True,
    )
    assert p.returncode == 0, p.stderr[-2000:]
    t = subprocess.run(
        [py, "-m", "pytest", "-q", "-p", "no:cacheprovider", str(TEMPLATE / "tests")],
        capture_output=True,
        text=True,
        cwd=tmp_path,
    )
    assert t.returncode == 0, t.stdout[-2000:]
    run = tmp_path / "run"
    p = subprocess.run(
        [
            py,
            "-m",
            "peach.cli.train",
            "preset=tiny",
            "trainer.progress=false",
            "logger=csv",
            f"data_dir={tiny_data}",
            "encoder=mean_points",
            "aux=param",
            "+encoder.hparams.hidden=32",
            f"hydra.run.dir={run}",
        ],
        capture_output=True,
        text=True,
        timeout=300,
        cwd=tmp_path,
    )
    assert p.returncode == 0, p.stderr[-3000:]
    m = json.loads((run / "metrics.json").read_text())
    assert m["encoder"] == "mean_points" and m["n_params"]["encoder"] > 0
    assert m["test"]["param_mse"] is not None
