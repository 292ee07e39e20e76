"""The error floor of any simulator without context, per scene.

A context-free predictor sees the initial state but not the material, so the best it can do
is the mean trajectory over the task distribution; its full-rollout MSE is then the variance
of the trajectories about that mean. For a few initial conditions (loads, geometry, collider
path: one trajectory seed each), simulate every condition under materials drawn as the
training tasks draw them and report, in normalised coordinates over the predicted nodes and
frames 1..T-1:

* the floor: variance about the mean over materials (No Context cannot go below it; the
  unbiased estimate, as the materials are a sample), and
* staying still: the MSE of predicting the initial state for every frame.

Oracle / No Context can reach floor-limited values only when the floor is a large part of
the staying-still error, so the ratio floor / still says how much a scene's material shows.

    python benchmarks/no_context_floor.py --scene sheet_deformation [--data-dir data]
"""

from __future__ import annotations

import argparse
import time

import numpy as np

from peach.data.format import PREDICTED_NODE_TYPES, split_path
from peach.data.generate import build_scene, task_params, traj_rng


def _pos_scale(data_dir: str | None, scene, preset: str, trajs: list[np.ndarray]) -> float:
    """The training split's position scale when its file exists, else the trajectories'
    (all nodes, as ``compute_stats`` takes it)."""
    if data_dir is not None:
        path = split_path(data_dir, scene.name, preset, "train")
        if path.exists():
            from peach.data.dataset import TaskStore
            from peach.data.normalize import compute_stats

            return compute_stats(TaskStore(path, cache=False), scene.log_params).pos_scale
    x = np.concatenate([t.reshape(-1, t.shape[-1]) for t in trajs])
    return float(np.sqrt(x.var(0).mean()))


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--scene", required=True)
    ap.add_argument("--preset", default="small")
    ap.add_argument("--conditions", type=int, default=8, help="initial conditions")
    ap.add_argument("--materials", type=int, default=16, help="materials per condition")
    ap.add_argument("--data-dir", default=None, help="for the training split's pos_scale")
    ap.add_argument("--seed", type=int, default=12345)
    a = ap.parse_args()
    scene = build_scene(a.scene)
    preset = scene.preset(a.preset)
    t0 = time.perf_counter()
    runs = []  # per condition: [materials, T, N, D] positions of the predicted nodes
    every = []  # all nodes' positions, for the position scale when no data are given
    for g in range(a.conditions):
        trajs = []
        for k in range(a.materials):
            params = task_params(scene, preset, a.seed, "train", k)
            rec = scene.generate_trajectory(params, traj_rng(a.seed, "train", 0, g), preset)
            moving = np.isin(rec["node_type"], PREDICTED_NODE_TYPES)
            trajs.append(rec["mesh_pos"][:, moving].astype(np.float64))
            every.append(rec["mesh_pos"].astype(np.float64))
        runs.append(np.stack(trajs))
    scale = _pos_scale(a.data_dir, scene, a.preset, every)
    floors, stills = [], []
    for g, x in enumerate(runs):
        x = x / scale
        n = x.shape[0]  # unbiased: the materials are a sample of the task distribution
        floors.append(float(((x - x.mean(0)) ** 2)[:, 1:].mean()) * n / (n - 1))
        stills.append(float(((x - x[:, :1]) ** 2)[:, 1:].mean()))
        print(f"condition {g}: floor {floors[-1]:.3e}  staying still {stills[-1]:.3e}")
    floor, still = float(np.mean(floors)), float(np.mean(stills))
    print(
        f"{a.scene} ({a.preset}, pos_scale {scale:.4g}): No-Context floor {floor:.3e}, "
        f"staying still {still:.3e}, floor / still {floor / still:.2f} "
        f"({a.conditions} conditions x {a.materials} materials, {time.perf_counter() - t0:.0f} s)"
    )


if __name__ == "__main__":
    main()
