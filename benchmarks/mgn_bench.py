"""CPU timing of ``MgnSimulator``: one training step (forward + backward) and one full rollout.

``python benchmarks/mgn_bench.py [--threads 1] [--sizes 48x8 128x15]``.  The scene is
MaNGO's synthetic Deforming Block (``benchmarks/mango_bench.py``) with a 25-node collider:
B=1, T=52, N=106, ~660 directed edges.
"""

from __future__ import annotations

import argparse
import time
from collections.abc import Callable

import torch

# ``python benchmarks/mgn_bench.py`` puts this folder first on sys.path
from mango_bench import block_scene

from peach.interfaces.spec import ModelSpec
from peach_plugins.simulators.mgn.simulator import MgnSimulator


def best_of(fn: Callable[[], object], reps: int) -> float:
    """Best-of-``reps`` seconds after one warm-up (least disturbed by other processes)."""
    fn()
    best = float("inf")
    for _ in range(reps):
        t0 = time.perf_counter()
        fn()
        best = min(best, time.perf_counter() - t0)
    return best


def main() -> None:
    ap = argparse.ArgumentParser()
    ap.add_argument("--threads", type=int, nargs="+", default=[1])
    ap.add_argument("--sizes", nargs="+", default=["48x8", "128x15"])
    ap.add_argument("--reps", type=int, default=5)
    ap.add_argument("--steps-per-sample", type=int, default=4)
    args = ap.parse_args()
    target = block_scene(n_frames=52, n_collider=25)
    spec = ModelSpec(dim=2, n_params=1, n_frames=52, n_observed=26, n_points=512, latent_dim=128)
    latent = torch.randn(1, 128, requires_grad=True)
    B, T, N, _ = target.mesh_pos.shape
    print(f"B={B} T={T} N={N} E={target.edges.shape[2]} k={args.steps_per_sample}")
    for size in args.sizes:
        width, n_blocks = (int(v) for v in size.split("x"))
        torch.manual_seed(0)
        sim = MgnSimulator(
            spec, 128, width=width, n_blocks=n_blocks, steps_per_sample=args.steps_per_sample
        )
        n_par = sum(p.numel() for p in sim.parameters())

        def train_step(sim: MgnSimulator = sim) -> None:
            sim.train()
            sim.zero_grad(set_to_none=True)
            sim.training_loss(target, latent).backward()

        def rollout(sim: MgnSimulator = sim) -> None:
            sim.eval()
            with torch.no_grad():
                sim.rollout(target, latent)

        row = [f"width {width:4d} blocks {n_blocks:3d} params {n_par / 1e6:6.3f}M"]
        for th in args.threads:
            torch.set_num_threads(th)
            tr = best_of(train_step, args.reps) * 1e3
            ro = best_of(rollout, args.reps) * 1e3
            row.append(f"{th} thr: train step {tr:7.1f} ms, rollout {ro:7.1f} ms")
        print(" | ".join(row), flush=True)


if __name__ == "__main__":
    main()
