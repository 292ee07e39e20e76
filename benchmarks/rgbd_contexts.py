"""PEACH against No Context on the Trampoline's test split, with contexts from the dataset's
clean clouds and from rendered RGB-D recordings run through the depth pipeline.

    python benchmarks/rgbd_contexts.py --peach <run dir> --no-context <run dir> \\
        [--split data/trampoline/small/test.h5] [--tasks 8] [--contexts 8] [--json FILE]

For every test task, its first C trajectories are the context: once as the dataset stores
them (the scene's ray-cast clouds) and once rendered by the Trampoline's RGB-D rig (stereo
noise, the robot arm, the board; `peach_plugins.scenes.trampoline.rgbd`) and recovered by
`peach.depth.process_recording` with the extrinsics from the ArUco board, as `peach-observe`
does. Each context is encoded once; the task's remaining trajectories are simulated from
their initial states with each latent, and with the No-Context model. The error is the
full-rollout MSE of the test metric (normalised coordinates, predicted nodes, frames
1..T-1). Also printed: how far the pipeline's latent lies from the clean one, relative to
how far latents of different tasks lie apart.
"""

from __future__ import annotations

import argparse
import json
import platform
import time
from datetime import date
from pathlib import Path

import numpy as np
import torch

import peach
from peach.data.dataset import TaskStore
from peach.depth.pipeline import PipelineConfig, process_recording
from peach.depth.recording import from_arrays
from peach.inference import contexts_from_file, states_from_file
from peach_plugins.scenes.trampoline import Trampoline
from peach_plugins.scenes.trampoline.rgbd import Rig, render_record


def rollout_mse(pred: np.ndarray, truth: np.ndarray, node_type: np.ndarray, scale: float) -> float:
    """The test metric: squared error in normalised units over predicted nodes (free, rigid),
    every dimension, frames 1..T-1."""
    keep = np.isin(node_type, (0, 3))
    err = ((pred[1:, keep] - truth[1:, keep]) / scale) ** 2
    return float(err.mean())


def mean_mse(preds, states: list[dict], scale: float) -> float:
    errs = [
        rollout_mse(p, s["truth"], s["node_type"], scale)
        for p, s in zip(preds, states, strict=True)
    ]
    return float(np.mean(errs))


def pipeline_contexts(
    store: TaskStore, task: int, n: int, n_points: int, rng: np.random.Generator
) -> list:
    diameter = float(store.params(task)[Trampoline.param_names.index("ball_diameter")])
    cfg = PipelineConfig(ball_diameter=diameter, n_points=n_points)
    out = []
    for j in range(n):
        fields, _ = render_record(store.traj(task, j), Rig(), rng)
        ctx, _ = process_recording(from_arrays(fields, f"task {task}, trajectory {j}"), cfg)
        out.append(ctx)
    return out


def _run_dir(path: str) -> Path:
    p = Path(path)
    ckpt = p / "checkpoints" / "best.ckpt" if p.is_dir() else p
    if not ckpt.exists():
        raise SystemExit(f"{ckpt}: no checkpoint (give a run directory or a .ckpt file)")
    return ckpt


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--peach", required=True, help="PEACH run directory (or checkpoint)")
    ap.add_argument("--no-context", required=True, help="No-Context run directory (or checkpoint)")
    ap.add_argument("--split", default="data/trampoline/small/test.h5")
    ap.add_argument("--tasks", type=int, default=8)
    ap.add_argument("--contexts", type=int, default=8)
    ap.add_argument("--seed", type=int, default=0)
    ap.add_argument("--json", type=Path, default=None)
    a = ap.parse_args()
    torch.set_num_threads(1)
    model, baseline = peach.load(_run_dir(a.peach)), peach.load(_run_dir(a.no_context))
    if model.scene != "trampoline":
        raise SystemExit(f"--peach: a {model.scene!r} model; this benchmark renders the Trampoline")
    store = TaskStore(a.split)
    rng = np.random.default_rng(a.seed)
    scale = float(model.stats.pos_scale)
    rows, latents = [], {"clean": [], "pipeline": []}
    t0 = time.perf_counter()
    for task in range(min(a.tasks, store.n_tasks)):
        contexts = {
            "clean": contexts_from_file(a.split, task, a.contexts),
            "pipeline": pipeline_contexts(store, task, a.contexts, model.spec.n_points, rng),
        }
        states = states_from_file(a.split, task, range(a.contexts, store.n_traj(task)))
        nc = baseline.simulate(states, None)
        row = {"task": task, "targets": len(states)}
        for name, ctx in contexts.items():
            z = model.encode(ctx)
            latents[name].append(z.numpy())
            pred = model.simulate(states, z)
            row[name] = mean_mse(pred, states, scale)
        row["no_context"] = mean_mse(nc, states, scale)
        rows.append(row)
        print(
            f"task {task}: PEACH clean {row['clean']:.3e}, pipeline {row['pipeline']:.3e}, "
            f"No Context {row['no_context']:.3e}",
            flush=True,
        )
    zc, zp = np.stack(latents["clean"]), np.stack(latents["pipeline"])
    between = np.linalg.norm(zc[:, None] - zc[None], axis=-1)
    mean = {k: float(np.mean([r[k] for r in rows])) for k in ("clean", "pipeline", "no_context")}
    result = {
        "date": date.today().isoformat(),
        "machine": f"{platform.machine()}, 1 thread",
        "command": f"python benchmarks/rgbd_contexts.py --tasks {a.tasks} --contexts {a.contexts}"
        f" --seed {a.seed}",
        "mse": mean,
        "peach_over_no_context": {k: mean[k] / mean["no_context"] for k in ("clean", "pipeline")},
        "latent_shift_over_task_spread": float(
            np.linalg.norm(zp - zc, axis=1).mean()
            / max(between[np.triu_indices(len(zc), 1)].mean(), 1e-12)
        )
        if len(zc) > 1
        else None,
        "tasks": rows,
        "wall_s": time.perf_counter() - t0,
    }
    print(
        json.dumps(
            {
                k: result[k]
                for k in ("mse", "peach_over_no_context", "latent_shift_over_task_spread")
            }
        )
    )
    if a.json:
        a.json.parent.mkdir(parents=True, exist_ok=True)
        a.json.write_text(json.dumps(result, indent=1) + "\n")


if __name__ == "__main__":
    main()
