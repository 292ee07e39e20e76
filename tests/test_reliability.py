"""What survives what: kills, corrupt files, bad settings, full disks (docs/reliability.md)."""

import errno
import json
import os
import shutil
import signal
import subprocess
import time

import h5py
import numpy as np
import pytest
import torch
from conftest import BIN, run_cli

from peach.data.verify import verify_file
from peach.errors import DataError

TINY = ["preset=tiny", "trainer.progress=false", "logger=csv", "trainer.stability=false"]
# long enough to be killed midway, short enough for the suite: 5 checkpoints, 3 validations
RESUMABLE = ["seed=3", "trainer.max_steps=30", "trainer.val_every=10", "trainer.checkpoint_every=5"]


def _train(data, run_dir, *extra, check=True):
    return run_cli(
        "peach-train", *TINY, f"data_dir={data}", f"hydra.run.dir={run_dir}", *extra, check=check
    )


def _plan(data, run_dir, *overrides):
    """``plan_run`` in this process, on the config ``peach-train`` would compose."""
    from hydra import compose, initialize_config_dir

    from peach.paths import conf_dir
    from peach.training.run import plan_run

    with initialize_config_dir(str(conf_dir()), version_base="1.3"):
        cfg = compose("train", overrides=[*TINY, f"data_dir={data}", *overrides])
    return plan_run(cfg, run_dir)


def _step(ckpt) -> int:
    return int(torch.load(ckpt, map_location="cpu", weights_only=True)["global_step"])


@pytest.fixture(scope="module")
def uninterrupted(tiny_data, tmp_path_factory):
    run = tmp_path_factory.mktemp("uninterrupted")
    _train(tiny_data, run, *RESUMABLE, "trainer.ema_decay=0.9")
    return run


def test_killed_run_resumes_to_the_uninterrupted_result(tiny_data, uninterrupted, tmp_path):
    args = [*TINY, f"data_dir={tiny_data}", f"hydra.run.dir={tmp_path}", *RESUMABLE]
    args.append("trainer.ema_decay=0.9")
    proc = subprocess.Popen(
        [str(BIN / "peach-train"), *args], stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL
    )
    last = tmp_path / "checkpoints" / "last.ckpt"
    deadline = time.time() + 300
    while not last.exists() and proc.poll() is None and time.time() < deadline:
        time.sleep(0.05)
    proc.send_signal(signal.SIGKILL)
    proc.wait()
    assert not (tmp_path / "metrics.json").exists(), "the run finished before it was killed"
    killed_at = _step(last)
    assert 0 < killed_at < 30
    state = torch.load(last, map_location="cpu", weights_only=True)["callbacks"]
    before = next(v["train_seconds"] for k, v in state.items() if "PeriodicCheckpoint" in k)
    assert before > 0

    p = _train(tiny_data, tmp_path, *RESUMABLE, "trainer.ema_decay=0.9")  # the same command
    assert f"step {killed_at}" in p.stdout + p.stderr
    # the sampler continues mid-epoch, so Lightning's warning that it cannot is not shown
    assert "not resumable" not in p.stdout + p.stderr
    a = json.loads((uninterrupted / "metrics.json").read_text())
    b = json.loads((tmp_path / "metrics.json").read_text())
    assert b["train"]["resumed_from_step"] == killed_at and b["train"]["steps"] == 30
    # the wall time counts the killed segment (up to its checkpoint) and this one; both
    # figures are rounded to 0.01 s on their own, so their sum may differ by one such step
    assert before < b["train"]["wall_s"] <= before + b["train"]["segment_wall_s"] + 0.01

    def results(m: dict) -> dict:  # all but the timings and where the run resumed
        return {k: v for k, v in m.items() if k not in ("speed", "train", "run")} | {
            "steps": m["train"]["steps"]
        }

    assert results(a) == results(b)  # value for value: test MSEs, parameter MSE, sizes
    # the CSV history before the kill is kept and continued, not started over
    rows = (tmp_path / "csv" / "metrics.csv").read_text().splitlines()
    ref = (uninterrupted / "csv" / "metrics.csv").read_text().splitlines()
    assert len(rows) == len(ref) and rows[:-1] == ref[:-1]  # the last row holds timings


def test_training_clock_stops_when_fit_ends(tmp_path):
    """What runs after fit (loading the best checkpoint, testing) is not training time, so the
    run's total never exceeds the earlier segments plus this one's fit."""
    from peach.training.checkpoint import PeriodicCheckpoint

    clock = PeriodicCheckpoint(tmp_path, every=1)
    clock.load_state_dict({"train_seconds": 1.5})
    clock.on_train_start(None, None)
    time.sleep(0.02)
    clock.on_train_end(None, None)
    ended = clock.train_seconds()
    time.sleep(0.05)
    assert 1.52 <= ended == clock.train_seconds() == clock.state_dict()["train_seconds"]


def test_finished_run_leaves_last_checkpoint_at_its_final_step(uninterrupted):
    ckpts = sorted(p.name for p in (uninterrupted / "checkpoints").iterdir())
    assert ckpts == ["best.ckpt", "last.ckpt"]
    assert _step(uninterrupted / "checkpoints" / "last.ckpt") == 30


def test_fresh_start_replaces_stale_checkpoints(tiny_data, tmp_path):
    _train(tiny_data, tmp_path, "seed=1")
    (tmp_path / "metrics.json").unlink()
    _train(tiny_data, tmp_path, "seed=1", "resume=false")
    assert sorted(p.name for p in (tmp_path / "checkpoints").iterdir()) == [
        "best.ckpt",
        "last.ckpt",
    ]


def test_run_directory_names_the_overrides(tiny_data, tmp_path):
    common = [*TINY, f"data_dir={tiny_data}", "method=no_context", "trainer.max_steps=2"]
    run_cli("peach-train", *common, cwd=tmp_path)
    run_cli("peach-train", *common, "trainer.lr=3e-3", cwd=tmp_path)
    dirs = sorted(p.name for p in (tmp_path / "runs" / "default" / "deforming_block").iterdir())
    assert dirs == [
        "no_context_aux-none_seed0_preset=tiny,trainer.lr=3e-3,trainer.max_steps=2,"
        "trainer.stability=false",
        "no_context_aux-none_seed0_preset=tiny,trainer.max_steps=2,trainer.stability=false",
    ]
    m = json.loads(
        (tmp_path / "runs/default/deforming_block" / dirs[0] / "metrics.json").read_text()
    )
    assert m["run"] == dirs[0]
    # too long to read: a short hash instead, still one directory per configuration
    from peach.training.identity import run_suffix

    long = ",".join(f"trainer.k{i}=1" for i in range(12))
    assert run_suffix(long).startswith("_cfg-") and len(run_suffix(long)) == 13
    assert run_suffix(long) != run_suffix(long.replace("k11=1", "k11=2"))


def test_other_configuration_in_a_run_directory_is_refused(tiny_data, uninterrupted, tmp_path):
    shutil.copytree(uninterrupted, tmp_path / "run")
    before = (tmp_path / "run" / "metrics.json").read_bytes()
    p = _train(tiny_data, tmp_path / "run", *RESUMABLE, "trainer.lr=5e-3", check=False)
    assert p.returncode == 2
    assert "trainer.lr: saved 0.001, now 0.005" in p.stderr
    assert (tmp_path / "run" / "metrics.json").read_bytes() == before  # nothing lost
    p = _train(tiny_data, tmp_path / "run", *RESUMABLE, "trainer.ema_decay=0.9")
    assert "skipping" in p.stdout


def test_swapped_encoder_is_named_in_the_metrics(tiny_data, tmp_path):
    _train(tiny_data, tmp_path, "encoder=oracle", "aux=none", "trainer.max_steps=2")
    m = json.loads((tmp_path / "metrics.json").read_text())
    assert m["method"] == "peach+encoder=oracle" and m["encoder"] == "oracle"


@pytest.fixture
def broken_checkpoints(uninterrupted, tmp_path):
    good = (uninterrupted / "checkpoints" / "last.ckpt").read_bytes()
    (tmp_path / "empty.ckpt").write_bytes(b"")
    (tmp_path / "truncated.ckpt").write_bytes(good[: len(good) // 2])
    # a byte inside the largest stored tensor: the zip still opens, only its CRC is wrong
    import zipfile

    with zipfile.ZipFile(uninterrupted / "checkpoints" / "last.ckpt") as zf:
        info = max(zf.infolist(), key=lambda i: i.file_size)
    h = info.header_offset  # local header: 30 bytes, then its own name and extra field
    start = h + 30 + int.from_bytes(good[h + 26 : h + 28], "little")
    start += int.from_bytes(good[h + 28 : h + 30], "little")
    flipped = bytearray(good)
    flipped[start + info.file_size // 2] ^= 0xFF
    (tmp_path / "flipped.ckpt").write_bytes(bytes(flipped))
    return tmp_path


@pytest.mark.parametrize(
    "ckpt,expect",
    [
        ("http://example.org/x.ckpt", "remote checkpoints are not loaded"),
        ("{tmp}/missing.ckpt", "no such checkpoint file"),
        ("{tmp}/empty.ckpt", "the file is empty"),
        ("{tmp}/truncated.ckpt", "not a complete torch checkpoint"),
        ("{tmp}/flipped.ckpt", "CRC mismatch"),
    ],
)
def test_unsafe_or_broken_checkpoint_is_refused(tiny_data, broken_checkpoints, ckpt, expect):
    from peach.training.checkpoint import CheckpointError

    with pytest.raises(CheckpointError, match=expect):
        _plan(
            tiny_data,
            broken_checkpoints / "run",
            f"ckpt_path={ckpt.format(tmp=broken_checkpoints)}",
        )


def test_refused_checkpoint_ends_the_command_and_writes_nothing(tiny_data, broken_checkpoints):
    run = broken_checkpoints / "run"
    p = _train(tiny_data, run, f"ckpt_path={broken_checkpoints / 'flipped.ckpt'}", check=False)
    assert p.returncode == 2 and "CRC mismatch" in p.stderr and "Traceback" not in p.stderr
    assert not run.exists()


@pytest.mark.parametrize(
    "arg,expect",
    [
        ("trainer.max_steps=0", "trainer.max_steps=0: expected an integer >= 1"),
        ("trainer.max_steps=-1", "trainer.max_steps=-1: expected an integer >= 1"),
        ("trainer.max_steps=-5", "trainer.max_steps=-5: expected an integer >= 1"),
        ("trainer.lr=nan", "trainer.lr=nan: expected a finite number > 0"),
        ("trainer.batch_size=0", "trainer.batch_size=0: expected an integer >= 1"),
        ("trainer.lr_schedule=linear", "expected one of cosine, constant"),
        ("seed=-1", "seed=-1: expected an integer >= 0"),
        ("jobs=abc", "jobs='abc': expected an integer >= 1"),
        ("trainer.test_context_sizes=[0,2]", "expected a list of integers >= 1"),
        ("trainer.ema_decay=1.0", "expected a finite number in (0, 1) or null"),
    ],
)
def test_bad_training_setting_is_named_with_what_is_allowed(tiny_data, tmp_path, arg, expect):
    from peach.errors import ConfigError

    with pytest.raises(ConfigError) as exc:
        _plan(tiny_data, tmp_path / "run", arg)
    assert expect in str(exc.value)


def test_bad_training_setting_ends_the_command_and_writes_nothing(tiny_data, tmp_path):
    run = tmp_path / "run"
    p = _train(tiny_data, run, "trainer.lr=nan", "trainer.batch_size=0", check=False)
    assert p.returncode == 2 and "Traceback" not in p.stderr, p.stderr[-2000:]
    assert "trainer.lr=nan" in p.stderr and "trainer.batch_size=0" in p.stderr
    assert not run.exists()


@pytest.mark.parametrize(
    "arg,expect",
    [("jobs=abc", "jobs='abc': expected an integer >= 1"), ("seed=-1", "seed=-1: expected")],
)
def test_bad_data_setting_leaves_no_staging(tmp_path, arg, expect):
    p = run_cli(
        "peach-data",
        "preset=tiny",
        f"data_dir={tmp_path / 'd'}",
        arg,
        "progress=false",
        check=False,
    )
    assert p.returncode == 2 and expect in p.stderr and "Traceback" not in p.stderr
    assert not (tmp_path / "d").exists()


def test_bad_report_option_is_refused(tmp_path):
    p = run_cli(
        "peach-report", str(tmp_path / "nothing"), "--out", str(tmp_path / "r"), check=False
    )
    assert p.returncode == 2 and "nothing" in p.stderr and "Traceback" not in p.stderr


def _flip_in_chunk(path, dataset: str) -> None:
    """Flip four bytes in the middle of ``dataset``'s first stored chunk."""
    with h5py.File(path, "r") as f:
        info = f[dataset].id.get_chunk_info(0)
    with open(path, "r+b") as fh:
        fh.seek(info.byte_offset + info.size // 2)
        b = bytearray(fh.read(4))
        fh.seek(info.byte_offset + info.size // 2)
        fh.write(bytes(x ^ 0x5A for x in b))


@pytest.fixture
def data_copy(tiny_data, tmp_path):
    d = tmp_path / "data"
    shutil.copytree(tiny_data, d)
    return d


def _relaid(src, dst) -> None:
    """``src`` rewritten with another HDF5 layout: contiguous, no checksums, no compression."""
    with h5py.File(src, "r") as f, h5py.File(dst, "w") as g:

        def copy(name, obj):
            if isinstance(obj, h5py.Dataset):
                g.create_dataset(name, data=obj[()])
            else:
                g.require_group(name)
            g[name].attrs.update(dict(obj.attrs))

        f.visititems(copy)
        g.attrs.update(dict(f.attrs))


def test_data_digest_follows_the_content_not_the_file_layout(data_copy, tmp_path):
    path = data_copy / "deforming_block" / "tiny" / "test.h5"
    digest, fields = (verify_file(path)[k] for k in ("sha256", "field_sha256"))
    assert {"params", "mesh_pos", "pc_pos", "sdf_value"} <= set(fields)
    _relaid(path, tmp_path / "relaid.h5")
    assert (tmp_path / "relaid.h5").read_bytes() != path.read_bytes()
    assert verify_file(tmp_path / "relaid.h5")["sha256"] == digest
    with h5py.File(path, "a") as f:  # the generating environment is recorded, not digested
        recorded = json.loads(f.attrs["environment"])
        assert recorded["packages"]["numpy"] == np.__version__
        f.attrs["environment"] = json.dumps({**recorded, "cpu": "another CPU"})
    assert verify_file(path)["sha256"] == digest
    with h5py.File(path, "a") as f:
        f["task_00000/traj_00/mesh_pos"][0, 0, 0] += 1e-3
    changed = verify_file(path)
    assert changed["sha256"] != digest
    assert {k for k, v in changed["field_sha256"].items() if fields[k] != v} == {"mesh_pos"}
    with h5py.File(path, "a") as f:
        f["task_00000"].attrs["params"] = f["task_00000"].attrs["params"] * 1.01
    assert verify_file(tmp_path / "relaid.h5")["sha256"] == digest != verify_file(path)["sha256"]


def test_metrics_record_the_data_and_a_resume_on_changed_data_is_refused(
    data_copy, uninterrupted, tmp_path
):
    m = json.loads((uninterrupted / "metrics.json").read_text())
    tiny = data_copy / "deforming_block" / "tiny"
    verified = {s: verify_file(tiny / f"{s}.h5") for s in m["data"]}
    assert m["data"] == {
        s: {"sha256": v["sha256"], "fields": v["field_sha256"]} for s, v in verified.items()
    }
    assert set(m["data"]) == {"train", "val", "test"}
    assert m["environment"]["run"]["packages"]["torch"] == torch.__version__
    with h5py.File(tiny / "test.h5", "r") as f:
        assert m["environment"]["data"]["test"] == json.loads(f.attrs["environment"])
    assert json.loads((uninterrupted / "data.json").read_text()) == {
        s: d["sha256"] for s, d in m["data"].items()
    }
    run = tmp_path / "run"
    shutil.copytree(uninterrupted, run)
    (run / "metrics.json").unlink()  # a run killed while testing: resumes at its last step
    with h5py.File(tiny / "train.h5", "a") as f:
        f["task_00000/traj_00/mesh_pos"][1, 0, 0] += 1e-3
    p = _train(data_copy, run, *RESUMABLE, "trainer.ema_decay=0.9", check=False)
    assert p.returncode == 2, p.stderr
    assert "the data changed since this run started (train: " in p.stderr
    assert not (run / "metrics.json").exists()


def test_flipped_bytes_in_a_dataset_are_found_and_named(data_copy):
    path = data_copy / "deforming_block" / "tiny" / "test.h5"
    assert verify_file(path)["checksummed"]
    _flip_in_chunk(path, "task_00001/traj_02/mesh_pos")
    with pytest.raises(DataError, match=r"test\.h5: task_00001/traj_02/mesh_pos is corrupt"):
        verify_file(path)
    p = run_cli("peach-data", "preset=tiny", f"data_dir={data_copy}", "verify=true", check=False)
    assert p.returncode == 2 and "task_00001/traj_02/mesh_pos is corrupt" in p.stderr


def test_training_refuses_a_corrupt_test_split_before_training(data_copy, tmp_path):
    _flip_in_chunk(data_copy / "deforming_block" / "tiny" / "test.h5", "task_00000/traj_00/pc_pos")
    p = _train(data_copy, tmp_path / "run", check=False)
    assert p.returncode == 2 and "test.h5: task_00000/traj_00/pc_pos is corrupt" in p.stderr
    assert not (tmp_path / "run" / "checkpoints").exists()  # found before any training


def test_file_of_another_preset_is_refused(data_copy, tmp_path):
    d = data_copy / "deforming_block" / "tiny"
    with h5py.File(d / "val.h5", "a") as f:
        f.attrs["preset"] = "tiny_ood"
    p = _train(data_copy, tmp_path / "run", check=False)
    assert p.returncode == 2 and "holds preset 'tiny_ood'" in p.stderr


def test_file_of_an_older_scene_version_is_refused(data_copy, tmp_path):
    """A scene whose physics or presets changed bumps its version; older files of it are not
    mixed into training, nor topped up by peach-data."""
    d = data_copy / "deforming_block" / "tiny"
    with h5py.File(d / "train.h5", "a") as f:
        f.attrs["generator"] = "peach-0.1.0/deforming_block-0"
    p = _train(data_copy, tmp_path / "run", check=False)
    assert p.returncode == 2
    assert "train.h5: generated by version 0 of scene 'deforming_block'" in p.stderr
    p = run_cli("peach-data", "preset=tiny", f"data_dir={data_copy}", check=False)
    assert p.returncode == 2 and "version 0" in p.stderr


def test_full_disk_while_assembling_leaves_no_file(tmp_path, monkeypatch):
    from peach.data import generate as gen

    class Usage:
        free = 1024

    monkeypatch.setattr(gen.shutil, "disk_usage", lambda _p: Usage)
    with pytest.raises(DataError, match="no space left on the device"):
        gen.generate(
            "deforming_block", "tiny", tmp_path, jobs=1, progress=False, log=lambda _m: None
        )
    out = tmp_path / "deforming_block" / "tiny"
    assert not list(out.glob("*.h5")) and not list(out.glob("*.tmp"))
    monkeypatch.undo()  # space again: the same call resumes from the staged trajectories
    gen.generate("deforming_block", "tiny", tmp_path, jobs=1, progress=False, log=lambda _m: None)
    assert verify_file(out / "train.h5")["trajectories"] > 0


def test_full_disk_while_checkpointing_keeps_the_previous_one(tmp_path, monkeypatch):
    from peach.errors import ConfigError
    from peach.training.checkpoint import AtomicCheckpointIO

    io = AtomicCheckpointIO()
    path = tmp_path / "last.ckpt"
    io.save_checkpoint({"global_step": 1, "w": torch.ones(3)}, path)

    def full(*_a, **_k):
        raise OSError(errno.ENOSPC, "No space left on device")

    monkeypatch.setattr(torch, "save", full)
    with pytest.raises(ConfigError, match="no space left.*previous checkpoint is kept"):
        io.save_checkpoint({"global_step": 2, "w": torch.zeros(3)}, path)
    monkeypatch.undo()
    assert io.load_checkpoint(path)["global_step"] == 1
    assert sorted(p.name for p in tmp_path.iterdir()) == ["last.ckpt"]


def test_data_workers_exit_when_their_parent_is_killed(tmp_path):
    proc = subprocess.Popen(
        [
            str(BIN / "peach-data"),
            "preset=small",
            f"data_dir={tmp_path}",
            "jobs=2",
            "progress=false",
        ],
        stdout=subprocess.DEVNULL,
        stderr=subprocess.DEVNULL,
    )

    def children(pid: int) -> list[int]:
        out = subprocess.run(["pgrep", "-P", str(pid)], capture_output=True, text=True).stdout
        return [int(x) for x in out.split()]

    deadline = time.time() + 120
    while len(children(proc.pid)) < 2 and time.time() < deadline:
        time.sleep(0.2)
    kids = children(proc.pid)
    assert len(kids) >= 2, "the worker pool did not start"
    proc.kill()
    proc.wait()
    deadline = time.time() + 30
    while any(os.path.exists(f"/proc/{k}") for k in kids) and time.time() < deadline:
        for k in kids:  # reap what is ours; orphans are reaped by init
            try:
                os.waitpid(k, os.WNOHANG)
            except ChildProcessError:
                pass
        time.sleep(0.2)
    alive = [k for k in kids if os.path.exists(f"/proc/{k}") and _not_zombie(k)]
    assert not alive, f"workers {alive} outlived their parent"


def _not_zombie(pid: int) -> bool:
    try:
        return " Z " not in open(f"/proc/{pid}/stat").read()
    except FileNotFoundError:
        return False


def test_settings_rules_name_option_value_and_range():
    from peach.errors import ConfigError
    from peach.settings import check_train

    good = {"trainer": {"lr": 1e-3, "max_steps": 10, "context_min": 1, "context_max": 8}}
    check_train(good)
    bad = {"trainer": {"lr": float("inf"), "max_steps": 10, "context_min": 5, "context_max": 2}}
    with pytest.raises(ConfigError) as exc:
        check_train(bad)
    msg = str(exc.value)
    assert "trainer.lr=inf: expected a finite number > 0" in msg
    assert "trainer.context_min=5, trainer.context_max=2: expected min <= max" in msg


def test_settings_added_later_keep_older_runs_resumable():
    """A config saved before ``trainer.strategy`` / ``trainer.num_nodes`` existed is the same
    run as today's default; another value of them is a different run."""
    from peach.training.identity import config_differences

    old = {"seed": 0, "trainer": {"lr": 1e-3, "devices": 1}}
    now = {"seed": 0, "trainer": {"lr": 1e-3, "devices": 1, "strategy": "auto", "num_nodes": 1}}
    assert config_differences(old, now) == []
    now["trainer"]["num_nodes"] = 2
    assert config_differences(old, now) == ["trainer.num_nodes: saved 1, now 2"]


def test_a_mesh_encoder_run_saved_before_its_displacement_scale_is_not_resumed_with_auto():
    """The mesh encoder's inputs changed scale when ``displacement_scale`` came: a run saved
    without it trained on unscaled displacements, so resuming it with "auto" is refused."""
    from peach.training.identity import config_differences

    old = {"seed": 0, "encoder": {"name": "mango_mesh", "hparams": {"width": 64}}}
    now = {"seed": 0, "encoder": {"name": "mango_mesh", "hparams": {"width": 64}}}
    now["encoder"]["hparams"]["displacement_scale"] = 1.0
    assert config_differences(old, now) == []
    now["encoder"]["hparams"]["displacement_scale"] = "auto"
    assert config_differences(old, now) == [
        "encoder.hparams.displacement_scale: saved 1.0, now 'auto'"
    ]
