"""``mango`` (with the ``mango_mesh`` encoder) at the public MaNGO code's Deforming Plate setting.

    python benchmarks/mango_side_by_side.py [--threads 1 2] [--repeats 5] [--json FILE]

The graph has the sizes MaNGO's Deforming Plate configuration was timed on: 138 nodes (a 9 x 9
triangulated plate, 81 nodes, and a 57-node scripted collider), 1,144 directed edges (mesh,
collider chain and the 308 nearest collider-plate pairs, both directions), T = 52 frames, 4
context trajectories and 1 target, 15 blocks of width 128, temporal kernel 7, latent 128, one
Linear + activation per edge and node update (``--mlp-layers 2`` adds a hidden layer), AdamW
and gradient clipping at 0.5. Each thread count runs in its own process, so that its peak
resident memory is its own: a full training step (forward, backward, clipping,
optimiser) and a no-grad forward (encode + rollout), alternating, after one warm-up round.

The reference figures of the public code (the ``mango`` repository of ALRhub, commit 4725b7f,
timed on this machine at that configuration) are printed beside ours; that code is not run
here.
"""

from __future__ import annotations

import argparse
import json
import resource
import subprocess
import sys
import time
from dataclasses import replace
from pathlib import Path

import numpy as np
import torch

# the public MaNGO code at its Deforming Plate configuration, this machine (seconds, GB)
REFERENCE = {
    "train_step_s": {"1": 6.9, "2": 4.6},
    "forward_s": {"1": 3.6, "2": 2.0},
    "peak_rss_gb": 5.0,
    "decoder_parameters": 3.0e6,
}
N_FRAMES, GRID, N_COLLIDER, N_PROXIMITY, N_CONTEXT = 52, 9, 57, 308, 4


def plate_graph(seed: int = 0):
    """Positions [T, 138, 2], node types [138] and directed edges [2, 1144] with their types."""
    g = torch.Generator().manual_seed(seed)
    ij = torch.stack(torch.meshgrid(torch.arange(GRID), torch.arange(GRID), indexing="ij"), -1)
    plate = ij.reshape(-1, 2).float() / (GRID - 1)
    idx = torch.arange(GRID * GRID).view(GRID, GRID)
    mesh = torch.cat(
        [
            torch.stack([idx[:-1, :].flatten(), idx[1:, :].flatten()]),
            torch.stack([idx[:, :-1].flatten(), idx[:, 1:].flatten()]),
            torch.stack([idx[:-1, :-1].flatten(), idx[1:, 1:].flatten()]),
        ],
        1,
    )
    n_plate = GRID * GRID
    s = torch.linspace(-1.0, 1.0, N_COLLIDER)
    collider0 = torch.stack([0.5 + 0.45 * s, 1.1 - 0.1 * s**2], -1)
    cidx = torch.arange(N_COLLIDER) + n_plate
    chain = torch.stack([cidx[:-1], cidx[1:]])
    d = torch.cdist(collider0, plate).flatten()
    near = d.topk(N_PROXIMITY, largest=False).indices  # the nearest collider-plate pairs
    prox = torch.stack([cidx[near // n_plate], near % n_plate])
    und = torch.cat([mesh, chain, prox], 1)
    edges = torch.cat([und, und.flip(0)], 1)
    etype = torch.cat(
        [torch.zeros(mesh.shape[1] + chain.shape[1]), torch.ones(prox.shape[1])]
    ).long()
    etype = etype.repeat(2)
    t = torch.linspace(0, 1, N_FRAMES)
    collider = collider0 - 0.3 * t[:, None, None] * torch.tensor([0.0, 1.0])
    squash = 1 - 0.2 * t[:, None, None] * plate[:, 1:2]
    plate_t = torch.cat(
        [plate[None, :, :1].expand(N_FRAMES, -1, -1), plate[None, :, 1:] * squash], -1
    )
    plate_t = plate_t + 1e-3 * torch.randn(N_FRAMES, n_plate, 2, generator=g)
    plate_t[0] = plate
    pos = torch.cat([plate_t, collider], 1)
    node_type = torch.zeros(n_plate + N_COLLIDER, dtype=torch.long)
    node_type[:GRID] = 1
    node_type[n_plate:] = 2
    return pos, node_type, edges, etype


def build(kernel: int, checkpoint_blocks: bool = False, mlp_layers: int = 1):
    """The module at the paper's sizes with MaNGO's kernel, and one task batch."""
    from hydra import compose, initialize_config_dir

    from peach.data.random_batch import random_task_batch
    from peach.interfaces.spec import ModelSpec
    from peach.paths import conf_dir
    from peach.training.module import PeachModule
    from peach.training.run import model_config

    with initialize_config_dir(str(conf_dir()), version_base="1.3"):
        cfg = compose(
            "train",
            overrides=[
                "scene=deforming_block",
                "preset=paper",
                "method=mango",
                f"simulator.hparams.kernel_size={kernel}",
                f"simulator.hparams.mlp_layers={mlp_layers}",
                f"++simulator.hparams.checkpoint_blocks={str(checkpoint_blocks).lower()}",
            ],
        )
    pos, node_type, edges, etype = plate_graph()
    n = pos.shape[1]
    spec = ModelSpec(
        dim=2, n_params=2, n_frames=N_FRAMES, n_observed=26, n_points=64, latent_dim=128
    )
    torch.manual_seed(0)
    module = PeachModule(
        model_config(cfg),
        spec.__dict__,
        {"pos_mean": [0.5, 0.5], "pos_scale": 0.3, "param_min": [0, 0], "param_max": [1, 1]},
        {"lr": 1e-4, "weight_decay": 1e-4, "max_steps": 1},
        augment={"enabled": False},
    )
    b = random_task_batch(spec, batch_size=1, n_context=N_CONTEXT, n_nodes=n)
    ctx_pos = pos[None, None] + 1e-3 * torch.randn(1, N_CONTEXT, N_FRAMES, n, 2)
    context = replace(b.context, mesh_pos=ctx_pos, mask=torch.ones(1, N_CONTEXT, dtype=torch.bool))
    return module, replace(b, context=context, target=plate_target(b.target)), edges.shape[1]


def plate_target(target):
    """``target`` (a one-row ``TargetBatch`` of random_task_batch) on the plate graph."""
    pos, node_type, edges, etype = plate_graph()
    n = pos.shape[1]
    return replace(
        target,
        mesh_pos=pos[None],
        node_type=node_type[None],
        node_mask=torch.ones(1, n, dtype=torch.bool),
        edges=edges[None],
        edge_mask=torch.ones(1, edges.shape[1], dtype=torch.bool),
        edge_type=etype[None],
    )


def worker(
    threads: int, repeats: int, kernel: int, checkpoint_blocks: bool, mlp_layers: int
) -> dict:
    torch.set_num_threads(threads)
    module, batch, n_edges = build(kernel, checkpoint_blocks, mlp_layers)
    rss0 = resource.getrusage(resource.RUSAGE_SELF).ru_maxrss / 1024
    opt = torch.optim.AdamW(module.parameters(), lr=1e-4, weight_decay=1e-4)

    def step() -> None:
        module.train()
        opt.zero_grad(set_to_none=True)
        module.losses(batch)["total"].backward()
        torch.nn.utils.clip_grad_norm_(module.parameters(), 0.5)
        opt.step()

    @torch.no_grad()
    def forward() -> None:
        module.eval()
        module(batch)

    times: dict[str, list[float]] = {"train_step_s": [], "forward_s": []}
    for r in range(repeats + 1):
        for name, fn in (("train_step_s", step), ("forward_s", forward)):
            t0 = time.perf_counter()
            fn()
            if r:
                times[name].append(time.perf_counter() - t0)
    peak = resource.getrusage(resource.RUSAGE_SELF).ru_maxrss / 1024
    count = module.n_params()
    return {
        "threads": threads,
        "nodes": int(batch.target.mesh_pos.shape[2]),
        "edges": int(n_edges),
        "frames": N_FRAMES,
        "contexts": N_CONTEXT,
        "kernel": kernel,
        "mlp_layers": mlp_layers,
        "checkpoint_blocks": checkpoint_blocks,
        **{
            k: {"median": float(np.median(v)), "min": float(min(v)), "max": float(max(v))}
            for k, v in times.items()
        },  # fmt: skip
        "peak_rss_mb": round(peak, 1),
        "rss_before_first_step_mb": round(rss0, 1),
        "parameters": count,
    }


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--threads", type=int, nargs="+", default=[1, 2])
    ap.add_argument("--repeats", type=int, default=5)
    ap.add_argument("--kernel", type=int, default=7, help="temporal kernel (MaNGO's code: 7)")
    ap.add_argument(
        "--mlp-layers", type=int, default=1,
        help="Linears per edge/node update (MaNGO's code: 1, one Linear + activation)",
    )  # fmt: skip
    ap.add_argument(
        "--checkpoint-blocks", action="store_true", help="recompute each block in the backward"
    )
    ap.add_argument("--json", type=Path, default=None)
    ap.add_argument("--worker", type=int, default=None, help=argparse.SUPPRESS)
    a = ap.parse_args()
    if a.worker is not None:
        print(json.dumps(worker(a.worker, a.repeats, a.kernel, a.checkpoint_blocks, a.mlp_layers)))
        return
    runs = []
    for th in a.threads:  # one process each: peak memory is per process
        out = subprocess.run(
            [sys.executable, __file__, "--worker", str(th), "--repeats", str(a.repeats),
             "--kernel", str(a.kernel), "--mlp-layers", str(a.mlp_layers)]
            + (["--checkpoint-blocks"] if a.checkpoint_blocks else []),
            check=True, capture_output=True, text=True,
        )  # fmt: skip
        runs.append(json.loads(out.stdout.strip().splitlines()[-1]))
    for r in runs:
        th = str(r["threads"])
        ref_step, ref_fwd = REFERENCE["train_step_s"].get(th), REFERENCE["forward_s"].get(th)
        print(
            f"{r['threads']} thread(s): step {r['train_step_s']['median']:.2f} s"
            + (f" ({r['train_step_s']['median'] / ref_step:.2f}x MaNGO's {ref_step} s)" if ref_step else "")
            + f", forward {r['forward_s']['median']:.2f} s"
            + (f" ({r['forward_s']['median'] / ref_fwd:.2f}x its {ref_fwd} s)" if ref_fwd else "")
            + f", peak RSS {r['peak_rss_mb'] / 1024:.2f} GB (its {REFERENCE['peak_rss_gb']} GB)"
            + f", simulator parameters {r['parameters']['simulator']:,}"
        )  # fmt: skip
    if a.json:
        a.json.parent.mkdir(parents=True, exist_ok=True)
        a.json.write_text(json.dumps({"reference": REFERENCE, "runs": runs}, indent=1) + "\n")


if __name__ == "__main__":
    main()
