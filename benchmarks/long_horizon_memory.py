"""Peak training memory of the paper-size MaNGO simulator against the trajectory length,
with and without block checkpointing (``simulator.hparams.checkpoint_blocks``).

Each (frames, checkpointing) pair runs in a fresh process, so the peak resident memory it
reports belongs to that configuration alone: the process builds the simulator (width 128,
15 blocks, temporal kernel 7, one Linear + activation per edge and node update, one latent
frame per frame: the paper's size) on the Deforming-Block-sized synthetic batch of
``mango_bench.py`` (97 nodes, ~570 edges) with T frames, takes one forward+backward to warm up and one more that is measured, and reports the
growth of its peak RSS over the state before the first step, the step's wall time, and the
bytes autograd saves for the backward (counted with saved-tensor hooks, each storage once):
the part of the memory that checkpointing targets. Every configuration runs under glibc's
default allocator settings and with a fixed mmap threshold (``MALLOC_MMAP_THRESHOLD_``).

    python benchmarks/long_horizon_memory.py [--frames 25 52 100 200] [--json FILE]
"""

from __future__ import annotations

import argparse
import json
import os
import resource
import subprocess
import sys
import time
from datetime import date
from pathlib import Path

import torch

# glibc's malloc by default raises its mmap threshold as large blocks are freed, after which
# freed activations stay in the heap and count in the RSS; a fixed threshold returns them
ALLOCATORS = {
    "glibc default": {},
    "glibc, mmap threshold 128 KiB": {"MALLOC_MMAP_THRESHOLD_": "131072"},
}


def _rss_mb() -> float:
    return resource.getrusage(resource.RUSAGE_SELF).ru_maxrss / 1024  # Linux: kB


def one(frames: int, checkpoint: bool) -> dict:
    from mango_bench import block_scene

    from peach.interfaces.spec import ModelSpec
    from peach_plugins.simulators.mango.simulator import MangoSimulator

    torch.set_num_threads(1)
    torch.manual_seed(0)
    target = block_scene(n_frames=frames)
    spec = ModelSpec(dim=2, n_params=1, n_frames=frames, n_observed=1, n_points=1, latent_dim=128)
    sim = MangoSimulator(
        spec,
        128,
        width=128,
        n_blocks=15,
        kernel_size=7,
        mlp_layers=1,
        decoder_layers=2,
        checkpoint_blocks=checkpoint,
    )
    latent = torch.randn(1, 128, requires_grad=True)
    before = _rss_mb()

    def step() -> float:
        t0 = time.perf_counter()
        sim.zero_grad(set_to_none=True)
        sim.training_loss(target, latent).backward()
        return time.perf_counter() - t0

    step()
    seconds = step()
    peak = _rss_mb() - before
    saved = {}  # storage -> bytes: what autograd keeps for the backward, counted once

    def pack(t: torch.Tensor) -> torch.Tensor:
        saved[t.untyped_storage().data_ptr()] = t.untyped_storage().nbytes()
        return t

    with torch.autograd.graph.saved_tensors_hooks(pack, lambda t: t):
        loss = sim.training_loss(target, latent)
    del loss
    return {
        "frames": frames,
        "checkpoint_blocks": checkpoint,
        "peak_rss_growth_mb": round(peak, 1),
        "saved_for_backward_mb": round(sum(saved.values()) / 2**20, 1),
        "step_s": round(seconds, 3),
        "params": sum(p.numel() for p in sim.parameters()),
    }


def plot(rows: list[dict], path: Path) -> None:
    """Memory against frames: saved activations and peak RSS under each allocator, with
    (dashed) and without (solid) block checkpointing."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    fig, ax = plt.subplots(figsize=(5.2, 3.6))
    series = [("saved for backward", None, "saved_for_backward_mb", "#4e79a7")]
    series += [
        (f"peak RSS, {a}", a, "peak_rss_growth_mb", c)
        for a, c in zip(ALLOCATORS, ("#e15759", "#59a14f"), strict=False)
    ]
    for label, alloc, key, color in series:
        want = alloc or next(iter(ALLOCATORS))  # saved bytes do not depend on the allocator
        for ckpt, ls in ((False, "-"), (True, "--")):
            pts = sorted(
                (r["frames"], r[key])
                for r in rows
                if r["checkpoint_blocks"] == ckpt and r["allocator"] == want
            )
            if pts:
                suffix = ", checkpointed" if ckpt else ""
                ax.plot([p[0] for p in pts], [p[1] for p in pts], ls=ls, marker="o", ms=3,
                        color=color, label=label + suffix)  # fmt: skip
    ax.set_xlabel("frames T")
    ax.set_ylabel("MB (one training step, 1 trajectory)")
    ax.set_title("Paper-size MaNGO simulator (3.01M parameters)", fontsize=9)
    ax.grid(alpha=0.3)
    ax.legend(fontsize=6)
    fig.tight_layout()
    path.parent.mkdir(parents=True, exist_ok=True)
    fig.savefig(path, dpi=130)
    plt.close(fig)


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("--frames", type=int, nargs="+", default=[25, 52, 100, 200])
    ap.add_argument("--json", default=None)
    ap.add_argument("--plot", default=None, help="PNG of memory against frames")
    ap.add_argument("--from-json", default=None, help="plot an earlier --json file, run nothing")
    ap.add_argument("--one", nargs=2, metavar=("FRAMES", "CHECKPOINT"), help=argparse.SUPPRESS)
    args = ap.parse_args()
    if args.one:
        print(json.dumps(one(int(args.one[0]), args.one[1] == "1")))
        return
    if args.from_json:
        plot(json.loads(Path(args.from_json).read_text())["rows"], Path(args.plot))
        return
    rows = []
    for alloc, extra in ALLOCATORS.items():
        for frames in args.frames:
            for ckpt in (False, True):
                out = subprocess.run(
                    [sys.executable, __file__, "--one", str(frames), str(int(ckpt))],
                    capture_output=True,
                    text=True,
                    check=True,
                    env={**os.environ, **extra},
                )
                rows.append({"allocator": alloc, **json.loads(out.stdout.strip().splitlines()[-1])})
                print(json.dumps(rows[-1]), flush=True)
    if args.json:
        from peach.io import atomic_write_text

        path = Path(args.json)
        path.parent.mkdir(parents=True, exist_ok=True)
        atomic_write_text(
            path, json.dumps({"date": date.today().isoformat(), "rows": rows}, indent=2)
        )
    if args.plot:
        plot(rows, Path(args.plot))


if __name__ == "__main__":
    main()
