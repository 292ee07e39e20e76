"""Data-parallel training (Lightning DDP, gloo on CPU) on the real tiny Deforming Block."""

import json
import os
import signal
import subprocess
import time

import pytest
import torch
import torch.distributed as dist
import torch.multiprocessing as mp
from conftest import BIN, run_cli

from peach.data.dataset import EpisodeSampler, TaskStore

TINY = ["preset=tiny", "trainer.progress=false", "logger=csv", "trainer.stability=false"]
# the Oracle without aux losses draws nothing at random in training, so the 2-process run
# sees what the 1-process run sees; 20 steps with checkpoints every 5 to be killed midway
RUN = [
    "method=oracle",
    "aux=none",
    "seed=3",
    "trainer.max_steps=20",
    "trainer.val_every=10",
    "trainer.checkpoint_every=5",
]
DDP = ["trainer.devices=2", "trainer.strategy=ddp"]


def _train(data, run_dir, *extra, check=True):
    return run_cli(
        "peach-train", *TINY, f"data_dir={data}", f"hydra.run.dir={run_dir}", *extra, check=check
    )


@pytest.fixture(scope="module")
def one_process(tiny_data, tmp_path_factory):
    run = tmp_path_factory.mktemp("one_process")
    _train(tiny_data, run, *RUN)
    return run


@pytest.fixture(scope="module")
def two_processes(tiny_data, tmp_path_factory):
    run = tmp_path_factory.mktemp("two_processes")
    p = _train(tiny_data, run, *RUN, *DDP)
    assert "MEMBER: 2/2" in p.stdout + p.stderr + (run / "train.log").read_text()
    return run


def test_sampler_shares_partition_the_global_batch(tiny_data):
    store = TaskStore(tiny_data / "deforming_block" / "tiny" / "train.h5")
    one = list(EpisodeSampler(store, 2, 1, 2, seed=7))
    shares = [list(EpisodeSampler(store, 2, 1, 2, seed=7, rank=r, world_size=2)) for r in (0, 1)]
    for b, batch in enumerate(one):
        got = shares[0][b] + shares[1][b]
        if len(batch) == 2:
            assert got == batch  # each process its half, together the global batch
        else:  # the epoch's short last batch: every process trains on its one episode
            assert got == batch * 2


def _merge_worker(rank: int, port: int, rows: torch.Tensor, out: dict) -> None:
    from peach_plugins.nn.normalizer import OnlineNormalizer

    dist.init_process_group("gloo", init_method=f"tcp://127.0.0.1:{port}", rank=rank, world_size=2)
    try:
        norm = OnlineNormalizer(3)
        norm.update(rows[:7] if rank == 0 else rows[7:])
        norm.update(rows[:0] if rank == 0 else rows[:4])  # one process without rows
        out[rank] = (norm.count.clone(), norm.mean.clone(), norm.std.clone())
    finally:
        dist.destroy_process_group()


def test_normalizer_merges_the_rows_of_every_process():
    from peach_plugins.nn.normalizer import OnlineNormalizer

    rows = torch.randn(12, 3, generator=torch.Generator().manual_seed(0)) * 3 + 1
    ref = OnlineNormalizer(3)
    ref.update(rows)
    ref.update(rows[:4])
    out = mp.Manager().dict()
    port = 29400 + os.getpid() % 500
    mp.start_processes(_merge_worker, args=(port, rows, out), nprocs=2, start_method="spawn")
    for rank in (0, 1):
        count, mean, std = out[rank]
        assert float(count) == 16
        torch.testing.assert_close(mean, ref.mean)
        torch.testing.assert_close(std, ref.std)


def test_two_processes_train_what_one_process_trains(one_process, two_processes):
    a = json.loads((one_process / "metrics.json").read_text())
    b = json.loads((two_processes / "metrics.json").read_text())
    assert b["train"]["steps"] == a["train"]["steps"] == 20
    # not bit-identical: gradients are averaged in another order, and the short last batch
    # of an epoch is repeated on the second process (docs/cluster.md)
    for c, mse in a["test"]["rollout_mse"].items():
        assert b["test"]["rollout_mse"][c] == pytest.approx(mse, rel=0.01)
    wa = torch.load(one_process / "checkpoints" / "last.ckpt", weights_only=True)["state_dict"]
    wb = torch.load(two_processes / "checkpoints" / "last.ckpt", weights_only=True)["state_dict"]
    keys = [k for k in wa if "normalizer" not in k and wa[k].is_floating_point()]
    va, vb = (torch.cat([w[k].flatten() for k in keys]) for w in (wa, wb))
    assert (va - vb).norm() / va.norm() < 0.01  # the same weights, to float error


def test_killed_two_process_run_resumes_to_the_uninterrupted_result(
    tiny_data, two_processes, tmp_path
):
    args = [*TINY, f"data_dir={tiny_data}", f"hydra.run.dir={tmp_path}", *RUN, *DDP]
    proc = subprocess.Popen(
        [str(BIN / "peach-train"), *args],
        stdout=subprocess.DEVNULL,
        stderr=subprocess.DEVNULL,
        start_new_session=True,  # its group holds the second process too
    )
    last = tmp_path / "checkpoints" / "last.ckpt"
    deadline = time.time() + 300
    while not last.exists() and proc.poll() is None and time.time() < deadline:
        time.sleep(0.05)
    os.killpg(proc.pid, signal.SIGKILL)
    proc.wait()
    assert not (tmp_path / "metrics.json").exists(), "the run finished before it was killed"
    killed_at = int(torch.load(last, weights_only=True)["global_step"])
    assert 0 < killed_at < 20

    p = _train(tiny_data, tmp_path, *RUN, *DDP)  # the same command
    assert f"step {killed_at}" in p.stdout + p.stderr
    a = json.loads((two_processes / "metrics.json").read_text())
    b = json.loads((tmp_path / "metrics.json").read_text())
    assert b["train"]["resumed_from_step"] == killed_at
    assert b["test"] == a["test"]


def test_a_sweep_over_several_processes_needs_an_external_launcher(tiny_data, tmp_path):
    p = run_cli(
        "peach-train", "-m", *TINY, f"data_dir={tiny_data}", f"hydra.sweep.dir={tmp_path}",
        *DDP, "seed=0,1", check=False,
    )  # fmt: skip
    assert p.returncode != 0 and "torchrun or SLURM" in p.stderr


def test_global_batch_must_split_evenly(tiny_data, tmp_path):
    p = _train(tiny_data, tmp_path, "trainer.devices=2", "trainer.batch_size=3", check=False)
    assert p.returncode == 2
    assert "trainer.batch_size=3" in p.stderr and "multiple of 2" in p.stderr


def test_submitit_local_tasks_train_what_two_processes_train(tiny_data, two_processes, tmp_path):
    """The SLURM path (one task per process, started by the launcher) run locally: two tasks
    of one ``submitit_local`` job join one data-parallel run."""
    run_cli(
        "peach-train", "-m", *TINY, f"data_dir={tiny_data}", f"hydra.sweep.dir={tmp_path}",
        *RUN, *DDP, "hydra/launcher=submitit_local", "hydra.launcher.tasks_per_node=2",
    )  # fmt: skip
    (metrics,) = tmp_path.glob("*/metrics.json")
    log = (metrics.parent / "train.log").read_text()
    assert "MEMBER: 2/2" in log + "".join(p.read_text() for p in tmp_path.rglob("*.out"))
    a = json.loads((two_processes / "metrics.json").read_text())
    b = json.loads(metrics.read_text())
    assert b["train"]["steps"] == a["train"]["steps"] == 20
    for c, mse in a["test"]["rollout_mse"].items():
        assert b["test"]["rollout_mse"][c] == pytest.approx(mse, rel=1e-3)


def test_submitit_local_task_count_must_match_the_devices(tiny_data, tmp_path):
    run_cli(
        "peach-train", "-m", *TINY, f"data_dir={tiny_data}", f"hydra.sweep.dir={tmp_path}",
        *RUN, "hydra/launcher=submitit_local", "hydra.launcher.tasks_per_node=2", check=False,
    )  # fmt: skip
    (err,) = tmp_path.glob("*/error.txt")
    assert "hydra.launcher.tasks_per_node=2" in err.read_text()
    assert "trainer.devices" in err.read_text()
    assert not list(tmp_path.glob("*/metrics.json"))
