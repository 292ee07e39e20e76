"""Forward+backward timing of ``MangoSimulator`` on a Deforming-Block-sized synthetic batch.

``python benchmarks/mango_bench.py [--threads 1 2] [--sizes 128x15 64x5 ...]
[--time-patch 1 2 4] [--compile blocks|rollout [--dynamic]] [--profile]``.
The batch: B=1, T=52, a 9x9 triangulated block (81 nodes) pushed by a 16-node scripted
collider, mesh + collider + proximity edges (~570 directed).
"""

from __future__ import annotations

import argparse
import time

import torch

from peach.data.batch import TargetBatch
from peach.interfaces.spec import ModelSpec
from peach_plugins.simulators.mango.simulator import MangoSimulator


def block_scene(
    n_frames: int = 52, grid: int = 9, n_collider: int = 16, seed: int = 0
) -> TargetBatch:
    g = torch.Generator().manual_seed(seed)
    T = n_frames
    ij = torch.stack(torch.meshgrid(torch.arange(grid), torch.arange(grid), indexing="ij"), -1)
    block = ij.reshape(-1, 2).float() / (grid - 1)  # [81, 2] in [0, 1]^2
    idx = torch.arange(grid * grid).view(grid, grid)
    pairs = [
        torch.stack([idx[:-1, :].flatten(), idx[1:, :].flatten()]),
        torch.stack([idx[:, :-1].flatten(), idx[:, 1:].flatten()]),
        torch.stack([idx[:-1, :-1].flatten(), idx[1:, 1:].flatten()]),
    ]
    n_block = grid * grid
    s = torch.linspace(-1.0, 1.0, n_collider)
    collider0 = torch.stack([0.5 + 0.4 * s, 1.15 - 0.1 * s**2], -1)  # an arc above the block
    cidx = torch.arange(n_collider) + n_block
    pairs.append(torch.stack([cidx[:-1], cidx[1:]]))
    d = torch.cdist(collider0, block)
    near = d.topk(4, largest=False).indices  # [16, 4]
    prox = torch.stack([cidx[:, None].expand_as(near).flatten(), near.flatten()])
    mesh = torch.cat(pairs, 1)
    und = torch.cat([mesh, prox], 1)
    edges = torch.cat([und, und.flip(0)], 1)
    etype = torch.cat([torch.zeros(mesh.shape[1]), torch.ones(prox.shape[1])]).long().repeat(2)
    N, E = n_block + n_collider, edges.shape[1]
    t = torch.linspace(0, 1, T)
    collider = collider0 - 0.3 * t[:, None, None] * torch.tensor([0.0, 1.0])  # pushes down
    squash = 1 - 0.2 * t[:, None, None] * block[:, 1:2]
    block_t = torch.cat([block[None, :, :1].expand(T, -1, -1), block[None, :, 1:] * squash], -1)
    block_t = block_t + 1e-3 * torch.randn(T, n_block, 2, generator=g)
    block_t[0] = block
    pos = torch.cat([block_t, collider], 1)[None]  # [1, T, N, 2]
    node_type = torch.zeros(1, N, dtype=torch.long)
    node_type[0, :grid] = 1  # bottom row clamped
    node_type[0, n_block:] = 2
    return TargetBatch(
        mesh_pos=pos,
        node_type=node_type,
        node_mask=torch.ones(1, N, dtype=torch.bool),
        edges=edges[None],
        edge_mask=torch.ones(1, E, dtype=torch.bool),
        edge_type=etype[None],
        time=t,
    )


def time_fwd_bwd(
    sim: MangoSimulator, target: TargetBatch, latent: torch.Tensor, reps: int, bf16: bool = False
) -> float:
    """Best-of-``reps`` seconds of one forward+backward (after one warm-up); the minimum is the
    least disturbed by other processes on a shared machine."""

    def step() -> None:
        sim.zero_grad(set_to_none=True)
        with torch.autocast("cpu", dtype=torch.bfloat16, enabled=bf16):
            loss = sim.training_loss(target, latent)
        loss.backward()

    step()
    best = float("inf")
    for _ in range(reps):
        t0 = time.perf_counter()
        step()
        best = min(best, time.perf_counter() - t0)
    return best


def main() -> None:
    ap = argparse.ArgumentParser()
    ap.add_argument("--threads", type=int, nargs="+", default=[1, 2])
    ap.add_argument("--sizes", nargs="+", default=["128x15", "64x5", "48x4", "32x3"])
    ap.add_argument("--reps", type=int, default=3)
    ap.add_argument("--mlp-layers", type=int, default=2)
    ap.add_argument("--checkpoint", action="store_true")
    ap.add_argument(
        "--time-patch", type=int, nargs="+", default=[1], help="frames per latent frame"
    )
    ap.add_argument("--bf16", action="store_true", help="CPU autocast to bfloat16")
    ap.add_argument(
        "--compile",
        choices=["none", "blocks", "rollout"],
        default="none",
        help="torch.compile each MangoBlock, or the whole rollout (inductor, CPU)",
    )
    ap.add_argument("--dynamic", action="store_true", help="compile with dynamic shapes")
    ap.add_argument(
        "--profile", action="store_true", help="print the torch.profiler op table of the last size"
    )
    args = ap.parse_args()
    target = block_scene()
    spec = ModelSpec(dim=2, n_params=1, n_frames=52, n_observed=26, n_points=512, latent_dim=128)
    latent = torch.randn(1, 128, requires_grad=True)
    print(f"N={target.mesh_pos.shape[2]} E={target.edges.shape[2]} T={target.mesh_pos.shape[1]}")
    runs = [(size, p) for size in args.sizes for p in args.time_patch]
    for size, patch in runs:
        width, n_blocks = (int(v) for v in size.split("x"))
        torch.manual_seed(0)
        sim = MangoSimulator(
            spec,
            128,
            width=width,
            n_blocks=n_blocks,
            mlp_layers=args.mlp_layers,
            checkpoint_blocks=args.checkpoint,
            time_patch=patch,
        )
        n_par = sum(p.numel() for p in sim.parameters())
        if args.compile == "blocks":
            for i, block in enumerate(sim.blocks):
                sim.blocks[i] = torch.compile(block, dynamic=args.dynamic)
        elif args.compile == "rollout":
            sim.rollout = torch.compile(sim.rollout, dynamic=args.dynamic)
        row = [f"width {width:4d} blocks {n_blocks:3d} patch {patch} params {n_par / 1e6:6.3f}M"]
        for th in args.threads:
            torch.set_num_threads(th)
            ms = time_fwd_bwd(sim, target, latent, args.reps, args.bf16) * 1e3
            row.append(f"{th} thr {ms:8.1f} ms")
        print(" | ".join(row), flush=True)
    if args.profile:
        from torch.profiler import ProfilerActivity, profile

        with profile(activities=[ProfilerActivity.CPU]) as prof:
            time_fwd_bwd(sim, target, latent, args.reps, args.bf16)
        print(prof.key_averages().table(sort_by="self_cpu_time_total", row_limit=15))


if __name__ == "__main__":
    main()
