"""Test-time optimisation against encoding, on a trained model and a test split.

For every test task, fit one latent to the task's first C context trajectories (frozen
simulator, Adam, one-sided Chamfer loss to their observed clouds; see
``peach.training.test_time_optimisation``), then roll out its test targets; beside it, the
same model's own encoding of the same contexts. Prints and writes (``--json``) the rollout
MSE of both, the wall time of the fit and of the encoding per task, and the Chamfer loss.

    python benchmarks/test_time_optimisation.py --checkpoint RUN/checkpoints/best.ckpt \\
        --data-dir data [--split test] [--iters 50] [--lr 0.05] [--init zeros|encoder] \\
        [--json FILE]
"""

from __future__ import annotations

import argparse
import json
import platform
import statistics
import time
from datetime import date
from pathlib import Path

import torch

import peach
from peach.data.dataset import EpisodeDataset, TaskStore, collate, eval_episodes
from peach.data.format import split_path
from peach.interfaces import masked_rollout_mse
from peach.io import atomic_write_text
from peach.training.test_time_optimisation import evaluate_tto


def encoded(model, dataset: EpisodeDataset, n_context: int, max_tasks: int | None) -> dict:
    """Rollout MSE and encode time per task with the model's own encoder, on the same tasks
    and targets as ``evaluate_tto``."""
    episodes = eval_episodes(dataset.store, n_context, n_context, None)
    tasks = sorted({e.task for e in episodes})[:max_tasks]
    mse, n, seconds, rollout = 0.0, 0, [], []
    with torch.no_grad():
        for task in tasks:
            eps = [e for e in episodes if e.task == task]
            batch = collate([dataset[e] for e in eps])
            t0 = time.perf_counter()
            _, z = model.encode(collate([dataset[eps[0]]]))  # the task's contexts, once
            t1 = time.perf_counter()
            z = None if z is None else z.expand(len(eps), -1)
            pred = model.simulator.rollout(batch.target, z)
            rollout.append((time.perf_counter() - t1) / len(eps))
            seconds.append(t1 - t0)
            mse += float(masked_rollout_mse(pred, batch.target)) * len(eps)
            n += len(eps)
    return {
        "rollout_mse": mse / n,
        "encode_seconds_per_task": statistics.median(seconds),
        "rollout_seconds_per_target": statistics.median(rollout),
    }


def _method(checkpoint: Path) -> str | None:
    """The run's ``method_name`` from the ``config.yaml`` beside its ``checkpoints/``."""
    import yaml

    cfg = checkpoint.parent.parent / "config.yaml"
    return (yaml.safe_load(cfg.read_text()) or {}).get("method_name") if cfg.exists() else None


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("--checkpoint", required=True)
    ap.add_argument("--data-dir", default="data")
    ap.add_argument("--preset", default="small", help="dataset preset of the split")
    ap.add_argument("--split", default="test")
    ap.add_argument("--context", type=int, default=8)
    ap.add_argument("--iters", type=int, default=50)
    ap.add_argument("--lr", type=float, default=0.05)
    ap.add_argument("--init", default="zeros", choices=("zeros", "encoder"))
    ap.add_argument("--frames", type=int, default=8, help="observed frames per context")
    ap.add_argument("--max-tasks", type=int, default=None)
    ap.add_argument("--threads", type=int, default=1)
    ap.add_argument("--json", default=None)
    args = ap.parse_args()
    torch.set_num_threads(args.threads)
    torch.manual_seed(0)

    model = peach.load(args.checkpoint)
    path = split_path(args.data_dir, model.scene, args.preset, args.split)
    store = TaskStore(path, scene=model.scene, preset=args.preset)
    ds = EpisodeDataset(store, model.stats, model.collider_radius, with_sdf=False)
    tto = evaluate_tto(
        model.module,
        ds,
        args.context,
        iters=args.iters,
        lr=args.lr,
        init=args.init,
        frames=args.frames,
        max_tasks=args.max_tasks,
        progress=True,
    )
    enc = encoded(model.module, ds, args.context, args.max_tasks)
    result = {
        "checkpoint": str(args.checkpoint),
        "scene": model.scene,
        "method": _method(Path(args.checkpoint)),
        "split": args.split,
        "tto": tto,
        "encoder": enc,
        "threads": args.threads,
        "machine": platform.machine(),
        "date": date.today().isoformat(),
    }
    text = json.dumps(result, indent=2)
    if args.json:
        Path(args.json).parent.mkdir(parents=True, exist_ok=True)
        atomic_write_text(args.json, text)
    print(text)


if __name__ == "__main__":
    main()
