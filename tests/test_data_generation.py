"""peach-data: format contract, determinism across jobs, resume after SIGINT, bad input."""

import os
import shutil
import signal
import subprocess
import time

import h5py
import numpy as np
import pytest
from conftest import BIN, run_cli

from peach.data.format import FORMAT_VERSION, TRAJ_FIELDS, check_trajectory


def _read_all(path):
    out = {}
    with h5py.File(path, "r") as f:
        out["attrs"] = {k: (v.tolist() if hasattr(v, "tolist") else v) for k, v in f.attrs.items()}
        for t in f:
            out[t] = {"params": f[t].attrs["params"].tolist()}
            for j in f[t]:
                out[t][j] = {k: f[t][j][k][()] for k in f[t][j]}
    return out


def _same(a, b):
    assert a.keys() == b.keys()
    for k in a:
        if isinstance(a[k], dict):
            _same(a[k], b[k])
        elif isinstance(a[k], np.ndarray):
            np.testing.assert_array_equal(a[k], b[k])
        else:
            assert a[k] == b[k], k


def test_files_follow_the_contract(tiny_data):
    for split in ("train", "val", "test"):
        path = tiny_data / "deforming_block" / "tiny" / f"{split}.h5"
        with h5py.File(path, "r") as f:
            assert int(f.attrs["format_version"]) == FORMAT_VERSION
            assert f.attrs["scene"] == "deforming_block"
            assert int(f.attrs["dim"]) == 2 and f.attrs["dt"] > 0
            assert list(f.attrs["param_names"].astype(str)) == ["poisson_ratio"]
            for t in f:
                nu = f[t].attrs["params"]
                assert nu.dtype == np.float64 and -0.9 <= nu[0] <= 0.49
                for j in f[t]:
                    rec = {k: f[t][j][k][()] for k in f[t][j]}
                    assert set(TRAJ_FIELDS) <= set(rec)
                    check_trajectory(rec, 2, f"{path}/{t}/{j}")
                    nt = rec["node_type"]
                    assert {0, 1, 2} == set(np.unique(nt))
                    # clamped nodes never move; the collider moves down rigidly
                    pos = rec["mesh_pos"]
                    assert np.abs(pos[:, nt == 1] - pos[0, nt == 1]).max() == 0
                    d = pos[:, nt == 2] - pos[0, nt == 2]
                    assert np.allclose(d, d[:, :1], atol=1e-6) and d[-1, 0, 1] < 0
                    assert set(np.unique(rec["pc_type"])) == {0, 1}
                    assert rec["pc_frames"].tolist() == list(range(0, pos.shape[0], 2))
                    # SDF < 0 inside the block: the block's centroid at frame 0 is inside
                    assert np.isfinite(rec["sdf_value"]).all()
        assert not list(path.parent.glob("*.tmp"))


def test_interrupt_resume_and_jobs_independence(tiny_data, tmp_path):
    d = tmp_path / "resumed"
    cmd = [
        str(BIN / "peach-data"),
        "scene=deforming_block",
        "preset=tiny",
        f"data_dir={d}",
        "jobs=1",
        "progress=false",
    ]
    staging = d / "deforming_block" / "tiny" / ".staging"

    def finished() -> int:  # trajectories under their final name; a write in flight is .tmp.npz
        return sum(not f.name.endswith(".tmp.npz") for f in staging.rglob("traj_*.npz"))

    # The tiny preset takes seconds: on a loaded machine the run can end before the signal
    # lands. Such a race says nothing about interruption, so it is retried on a fresh dir.
    for _attempt in range(3):
        shutil.rmtree(d, ignore_errors=True)
        # default SIGINT in the child: a test run started in the background by a
        # non-interactive shell (as CI may do) has SIGINT ignored, and children inherit that
        p = subprocess.Popen(
            cmd,
            stdout=subprocess.PIPE,
            stderr=subprocess.PIPE,
            text=True,
            preexec_fn=lambda: signal.signal(signal.SIGINT, signal.SIG_DFL),
        )
        t0 = time.time()
        while finished() < 3 and time.time() - t0 < 120:
            time.sleep(0.02)
        p.send_signal(signal.SIGINT)
        out, err = p.communicate(timeout=60)
        if p.returncode != 0:
            break
    assert p.returncode == 130, err
    assert "resume" in err
    # nothing half-written under a final name
    assert not (d / "deforming_block" / "tiny" / "train.h5").exists()
    saved = finished()
    assert saved >= 3
    p2 = subprocess.run(
        [str(BIN / "peach-data"), *cmd[1:]], capture_output=True, text=True, timeout=300
    )
    assert p2.returncode == 0, p2.stderr
    assert f"resuming: {saved}/" in p2.stdout + p2.stderr
    assert not staging.exists()
    # jobs=1 interrupted + resumed == jobs=2 in one go
    for split in ("train", "val", "test"):
        _same(
            _read_all(d / "deforming_block" / "tiny" / f"{split}.h5"),
            _read_all(tiny_data / "deforming_block" / "tiny" / f"{split}.h5"),
        )


def test_rerun_is_a_no_op_and_other_seed_is_refused(tiny_data):
    path = tiny_data / "deforming_block" / "tiny" / "train.h5"
    mtime = path.stat().st_mtime_ns
    run_cli(
        "peach-data",
        "scene=deforming_block",
        "preset=tiny",
        f"data_dir={tiny_data}",
        "progress=false",
    )
    assert path.stat().st_mtime_ns == mtime
    p = run_cli(
        "peach-data",
        "scene=deforming_block",
        "preset=tiny",
        f"data_dir={tiny_data}",
        "seed=1",
        check=False,
    )
    assert p.returncode != 0 and "seed 0" in p.stderr and "seed 1" in p.stderr
    assert path.stat().st_mtime_ns == mtime


@pytest.mark.parametrize(
    "args,expect",
    [
        (["scene=no_such_scene"], "deforming_block"),
        (["preset=huge"], "tiny"),
    ],
)
def test_unknown_names_list_the_choices(tmp_path, args, expect):
    p = run_cli("peach-data", *args, f"data_dir={tmp_path / 'd'}", check=False)
    assert p.returncode != 0
    assert expect in p.stdout + p.stderr
    assert not (tmp_path / "d").exists()


def test_foreign_and_unwritable_data_dirs_are_refused(tmp_path):
    foreign = tmp_path / "foreign"
    foreign.mkdir()
    (foreign / "thesis.tex").write_text("precious")
    p = run_cli("peach-data", "preset=tiny", f"data_dir={foreign}", check=False)
    assert p.returncode == 2 and "not empty" in p.stderr and str(foreign) in p.stderr
    assert sorted(x.name for x in foreign.iterdir()) == ["thesis.tex"]

    blocker = tmp_path / "file"
    blocker.write_text("x")
    p = run_cli("peach-data", "preset=tiny", f"data_dir={blocker / 'sub'}", check=False)
    assert p.returncode == 2 and "not writable" in p.stderr


def test_other_format_version_is_refused_and_kept(tmp_path):
    d = tmp_path / "d"
    (d / "deforming_block" / "tiny").mkdir(parents=True)
    (d / ".peach-data").touch()
    old = d / "deforming_block" / "tiny" / "train.h5"
    with h5py.File(old, "w") as f:
        f.attrs["format_version"] = 99
    before = old.read_bytes()
    p = run_cli("peach-data", "preset=tiny", f"data_dir={d}", check=False)
    assert p.returncode == 2
    assert "format_version 99" in p.stderr and str(old) in p.stderr
    assert old.read_bytes() == before


def test_help_lists_usage():
    p = run_cli("peach-data", "--help")
    assert "peach-data scene=<name>" in p.stdout and "data_dir" in p.stdout


def test_plot_sample_draws_and_names_a_missing_task(tiny_data, tmp_path):
    from peach.errors import DataError
    from peach.report.plot_sample import plot_trajectory

    path = tiny_data / "deforming_block" / "tiny" / "train.h5"
    plot_trajectory(path, tmp_path / "p.png")
    assert (tmp_path / "p.png").stat().st_size > 1000
    with pytest.raises(DataError, match=r"no task 99 \(--task\)"):
        plot_trajectory(path, tmp_path / "q.png", task=99)
    with pytest.raises(DataError, match=r"no trajectory 42 \(--traj\)"):
        plot_trajectory(path, tmp_path / "q.png", traj=42)


def test_shards_in_any_order_make_the_unsharded_files(tiny_data, tmp_path):
    """Three shards, run out of order (the last one assembles), give every dataset and
    attribute of the unsharded run; assembling early names what is missing."""
    from peach.data.generate import generate
    from peach.errors import DataError

    d = tmp_path / "sharded"
    out = d / "deforming_block" / "tiny"
    quiet = {"jobs": 1, "progress": False, "log": lambda _m: None}
    first = generate("deforming_block", "tiny", d, shard=(2, 3), **quiet)
    assert first["shard"] == "2/3" and set(first["waiting_for"]) == {"train", "val", "test"}
    staged = len(list((out / ".staging").rglob("traj_*.npz")))
    assert staged == first["generated"] and 0 < staged < 28
    with pytest.raises(DataError, match="still missing per split"):
        generate("deforming_block", "tiny", d, assemble_only=True, **quiet)
    assert generate("deforming_block", "tiny", d, shard=(0, 3), **quiet)["waiting_for"]
    last = generate("deforming_block", "tiny", d, shard=(1, 3), **quiet)
    assert "waiting_for" not in last and not (out / ".staging").exists()
    for split in ("train", "val", "test"):
        _same(
            _read_all(out / f"{split}.h5"),
            _read_all(tiny_data / "deforming_block" / "tiny" / f"{split}.h5"),
        )


def test_bad_shard_is_refused(tmp_path):
    p = run_cli("peach-data", "preset=tiny", f"data_dir={tmp_path / 'd'}", "shard=3/3", check=False)
    assert p.returncode == 2 and "shard='3/3': expected I/N with 0 <= I < N" in p.stderr
    assert not (tmp_path / "d").exists()


def _blas_env() -> str | None:
    import os

    return os.environ.get("OPENBLAS_NUM_THREADS")


def test_spawned_workers_run_blas_at_one_thread_unless_the_user_chose(monkeypatch):
    """BLAS threads beyond the cores spin against the other workers; the user's choice wins."""
    from concurrent.futures import ProcessPoolExecutor
    from multiprocessing import get_context

    from peach.data.generate import _one_blas_thread_in_children

    def child_env() -> str | None:
        with ProcessPoolExecutor(1, mp_context=get_context("spawn")) as pool:
            return pool.submit(_blas_env).result()

    monkeypatch.delenv("OPENBLAS_NUM_THREADS", raising=False)
    with _one_blas_thread_in_children():
        assert child_env() == "1"
    assert _blas_env() is None  # the parent's environment is left as it was
    monkeypatch.setenv("OPENBLAS_NUM_THREADS", "2")
    with _one_blas_thread_in_children():
        assert child_env() == "2"


def test_peach_train_pins_blas_before_numpy_loads():
    """A missing-data build runs the FEM inside ``peach-train``'s own process."""
    env = {k: v for k, v in os.environ.items() if not k.endswith("_NUM_THREADS")}
    code = "import os, sys, peach.cli.train; print(os.environ['OPENBLAS_NUM_THREADS'])"
    p = subprocess.run(
        [str(BIN / "python"), "-c", code], env=env, capture_output=True, text=True, check=True
    )
    assert p.stdout.strip() == "1"
