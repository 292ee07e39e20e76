"""The paper-scale training plan: operations per training step of every method on every
scene at the ``paper`` size, and the GPU-hours they imply.

For each scene it generates one ``paper``-preset trajectory (the real shapes), builds each
method at the ``paper`` size with random weights, and counts the matrix-multiply and
convolution operations (torch's FlopCounterMode) of one training loss's forward pass at
context sizes C = 1 and C = 8; training draws C uniformly from 1..8, so the mean step is the
linear interpolation at C = 4.5, and a forward + backward costs ~3x the forward's operations
(a Linear's or convolution's backward is two products of its forward's size). It also times
that forward pass on this CPU (one thread).

GPU time is extrapolated from the paper's own timing (RTX 5090, Trampoline, FACTS): one
rollout in ~352 ms and an encoding of C = 8 in 219 ms. The operations of our paper-size
PEACH Trampoline rollout and encoding over those times give the rate such a GPU sustained on
these models; a training step is taken to run at the rollout's rate. The estimate leaves
out data loading, validation and optimiser time.

    python benchmarks/paper_scale_plan.py [--scenes ...] [--methods ...] [--json FILE]
"""

from __future__ import annotations

import argparse
import json
import platform
import time
from datetime import date
from pathlib import Path
from types import SimpleNamespace

import torch
from torch.utils.flop_counter import FlopCounterMode

from peach.methods import methods

SCENES = ("deforming_block", "sheet_deformation", "bending_beam", "trampoline")
# every method, in the reports' column order (conf/method/*.yaml)
METHODS = tuple(
    sorted(methods(), key=lambda m: (methods()[m].order is None, methods()[m].order or 0, m))
)
PAPER_ROLLOUT_S = 0.352  # RTX 5090, Trampoline, paper size
PAPER_ENCODE8_S = 0.219
STEPS = 500_000  # conf/preset/paper.yaml max_steps
SEEDS = 4


class _GlobalOnly:
    """Stands in for FlopCounterMode's module tracker (a private attribute, checked with
    torch 2.13), whose hooks fail under no_grad on parameter views; only the global total is
    needed here."""

    parents = frozenset({"Global"})

    def __enter__(self):
        return self

    def __exit__(self, *exc) -> None:
        pass


def _flops(fn) -> float:
    fc = FlopCounterMode(display=False)
    fc.mod_tracker = _GlobalOnly()
    with fc:
        fn()
    return fc.get_total_flops()


@torch.no_grad()
def measure(scene: str, method: str, workload=None) -> tuple[dict, object]:
    """Operations and CPU time of ``method`` at the paper size on ``scene``; the workload
    (one generated trajectory) is returned for the scene's next method."""
    from peach.cli.bench import build
    from peach.speed import _batch

    args = SimpleNamespace(
        scene=scene, size="paper", method=method, checkpoint=None, repeats=1, threads=[1],
        batches=[1], fem_trajectories=0, overrides=[],
    )  # fmt: skip
    module, w, _, _ = build(args, workload)
    module.eval()
    with_sdf, with_mesh = "sdf" in module.aux, module.encoder.consumes == "mesh"
    out = {"parameters": sum(p.numel() for p in module.parameters())}
    for C in (1, 8):
        batch = _batch(w, C, 1, with_sdf, with_mesh)
        # counting runs the pass once, which also warms it up; the timed pass runs plain
        out[f"forward_gflop_c{C}"] = _flops(lambda b=batch: module.losses(b)["total"]) / 1e9
        t0 = time.perf_counter()
        module.losses(batch)
        out[f"forward_cpu_s_c{C}"] = time.perf_counter() - t0
    batch = _batch(w, 8, 1, False, with_mesh)
    out["encode8_gflop"] = _flops(lambda: module.encode(batch)) / 1e9
    _, z = module.encode(batch)
    out["rollout_gflop"] = _flops(lambda: module.simulator.rollout(batch.target, z)) / 1e9
    return out, w


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--scenes", nargs="+", default=list(SCENES))
    ap.add_argument("--methods", nargs="+", default=list(METHODS))
    ap.add_argument("--json", default=None)
    args = ap.parse_args()
    torch.set_num_threads(1)
    rows = {}
    for scene in args.scenes:
        w = None
        for method in args.methods:
            r, w = measure(scene, method, w)
            mean_fwd = r["forward_gflop_c1"] + (4.5 - 1) / 7 * (
                r["forward_gflop_c8"] - r["forward_gflop_c1"]
            )
            r["train_step_gflop"] = 3 * mean_fwd
            r["train_step_cpu_s"] = 3 * (
                r["forward_cpu_s_c1"]
                + (4.5 - 1) / 7 * (r["forward_cpu_s_c8"] - r["forward_cpu_s_c1"])
            )
            rows[f"{scene}/{method}"] = r
            print(scene, method, {k: round(v, 3) for k, v in r.items()}, flush=True)
    ref = rows.get("trampoline/peach")
    rate = None if ref is None else ref["rollout_gflop"] / PAPER_ROLLOUT_S
    enc_rate = None if ref is None else ref["encode8_gflop"] / PAPER_ENCODE8_S
    for r in rows.values():
        if rate:
            r["gpu_hours_per_run"] = STEPS * r["train_step_gflop"] / rate / 3600
        r["cpu_hours_per_run"] = STEPS * r["train_step_cpu_s"] / 3600
    result = {
        "date": date.today().isoformat(),
        "machine": f"{platform.machine()}, 1 thread (CPU timings); GPU extrapolated",
        "command": "python benchmarks/paper_scale_plan.py"
        + (f" --scenes {' '.join(args.scenes)}" if list(args.scenes) != list(SCENES) else "")
        + (f" --methods {' '.join(args.methods)}" if list(args.methods) != list(METHODS) else ""),
        "steps_per_run": STEPS,
        "seeds": SEEDS,
        "gpu_rate_gflop_per_s": rate,
        "gpu_encode_rate_gflop_per_s": enc_rate,
        "rows": rows,
    }
    if args.json:
        from peach.io import atomic_write_text

        Path(args.json).parent.mkdir(parents=True, exist_ok=True)
        atomic_write_text(args.json, json.dumps(result, indent=1))
    print(json.dumps({k: v for k, v in result.items() if k != "rows"}, indent=1))


if __name__ == "__main__":
    main()
