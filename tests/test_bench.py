"""peach-bench on the tiny preset: every figure the speed page and the report read."""

import json

import pytest
import torch
from conftest import run_cli


def _bench(out, *extra: str) -> dict:
    """peach-bench on the tiny preset, one thread, one repeat: its JSON."""
    run_cli(
        "peach-bench",
        *("--size", "tiny", "--threads", "1", "--repeats", "1", "--fem-trajectories", "1"),
        *extra,
        *("--json", str(out)),
    )
    return json.loads(out.read_text())


def test_bench_writes_the_figures(tmp_path):
    r = _bench(tmp_path / "b.json")
    assert set(r["encode_ms"]) == {str(c) for c in range(1, 9)}
    assert set(r["rollout_ms_per_trajectory"]) == {"1", "16", "64"}
    positive = [*r["encode_ms"].values(), *r["rollout_ms_per_trajectory"].values()]
    positive += [r["fem_ms_per_trajectory"], r["rollout_gflops"], r["matmul_gflops_per_s"]]
    assert all(v > 0 for v in positive)
    assert r["encode_gflops"]["8"] > r["encode_gflops"]["1"] > 0
    assert r["train_step_ms"]["min"] <= r["train_step_ms"]["median"] <= r["train_step_ms"]["max"]
    assert r["shapes"]["frames"] == 12 and r["by_threads"]["1"]["encode_ms"] == r["encode_ms"]
    assert r["heap"] == "reuse"  # glibc here
    assert r["environment"]["packages"]["torch"] == r["machine"]["torch"]
    assert r["environment"]["cpus"] == r["machine"]["cpu_count"]
    assert r["device"] == "cpu" and r["machine"]["device"] == "cpu" and "peak_device_mb" not in r


def test_bench_refuses_bad_arguments(tmp_path):
    p = run_cli("peach-bench", "--size", "tiny", "--repeats", "0", check=False)
    assert p.returncode == 2 and "--repeats, --threads and --batches must be >= 1" in p.stderr


@pytest.mark.parametrize(
    ("device", "message"),
    [
        ("gpu0", "is not a torch device"),
        ("meta", "expected cpu or cuda[:index]"),
        pytest.param(
            "cuda",
            "sees no CUDA device",
            marks=pytest.mark.skipif(torch.cuda.is_available(), reason="a CUDA device is here"),
        ),
    ],
)
def test_bench_names_a_device_it_cannot_time_on(device, message):
    p = run_cli("peach-bench", "--size", "tiny", "--device", device, check=False)
    assert p.returncode == 2 and f"--device {device!r}" in p.stderr and message in p.stderr


@pytest.mark.skipif(not torch.cuda.is_available(), reason="needs a CUDA device")
def test_bench_times_on_a_cuda_device(tmp_path):
    r = _bench(tmp_path / "g.json", "--batches", "1", "--device", "cuda")
    assert r["device"].startswith("cuda") and r["peak_device_mb"] > 0
    assert r["rollout_ms_per_trajectory"]["1"] > 0 and r["machine"]["device"] != "cpu"


def test_bench_times_compiled_rollouts(tmp_path):
    r = _bench(tmp_path / "c.json", "--batches", "2", "--compile")
    assert r["rollout_compiled"] is True and set(r["rollout_ms_per_trajectory"]) == {"2"}
    assert r["rollout_eager_ms_per_trajectory"]["2"] > 0
    # the warm-up call compiles: it is slower than the timed call
    assert r["rollout_first_call_ms"]["2"] > 2 * r["rollout_ms_per_trajectory"]["2"]


def test_bench_can_skip_the_training_step(tmp_path):
    r = _bench(tmp_path / "n.json", "--batches", "1", "--no-train-step")
    assert r["train_step_ms"] is None and r["rollout_ms_per_trajectory"]["1"] > 0
    assert r["peak_rss_mb"] > 0
