"""How large a scene's material signal is in the clouds an encoder sees, against their spacing.

For training trajectories of a scene, in the encoder's normalised units and at its cloud size
(every ``frame_stride``-th observed frame, FPS to ``points_per_frame`` points), it prints:

* the median nearest-neighbour spacing of those clouds;
* the RMS motion of the object's points between two encoder frames, from the mesh (clouds
  have no point correspondences);
* the object's extent along each axis, its relative change from the first observed frame to
  the frame where it is largest, on the mesh and on the encoder's clouds, and the Pearson
  correlation of that change with each material parameter across trajectories;
* the part of the extent change a linear fit on the parameter explains (its standard
  deviation across trajectories), in units of the point spacing: below one spacing, a feature
  made of offsets within a ball sees the material as a sub-spacing change of local geometry.

    python benchmarks/material_signal.py --data-dir data --scene deforming_block \
        --frame-stride 4 --points-per-frame 64
"""

from __future__ import annotations

import argparse

import numpy as np
import torch
from encoder_clouds import add_cloud_args, encoder_cloud, open_train_split

OBJECT_POINT = 0  # pc_type of the deforming object
OBJECT_NODES = (0, 1)  # node_type: free and clamped nodes of the deforming object


def _extent(points: np.ndarray) -> np.ndarray:
    """``[T, N, D]`` -> ``[T, D]``: the extent (max - min) along each axis per frame."""
    return points.max(axis=1) - points.min(axis=1)


def _relative_change(extent: np.ndarray) -> np.ndarray:
    """``[T, D]`` -> ``[D]``: the largest signed change from frame 0, relative to frame 0."""
    rel = extent / extent[:1] - 1.0
    return rel[np.abs(rel).argmax(axis=0), np.arange(rel.shape[1])]


def _explained_std(x: np.ndarray, y: np.ndarray) -> float:
    """Standard deviation of the linear fit of ``y`` on ``x`` across trajectories."""
    slope, icpt = np.polyfit(x, y, 1)
    return float(np.std(slope * x + icpt))


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    add_cloud_args(ap)
    ap.add_argument("--per-task", type=int, default=2, help="trajectories of each task")
    a = ap.parse_args()
    scene, store, stats = open_train_split(a)
    names = list(scene.param_names)
    params, mesh_change, cloud_change, motion, spacing, extent0 = [], [], [], [], [], []
    for task in range(store.n_tasks):
        for j in range(min(a.per_task, store.n_traj(task))):
            rec = store.traj(task, j)
            frames = rec["pc_frames"][:: a.frame_stride]
            mesh = stats.pos(rec["mesh_pos"])[frames][:, np.isin(rec["node_type"], OBJECT_NODES)]
            step = np.linalg.norm(np.diff(mesh, axis=0), axis=-1)  # [K'-1, N_obj]
            motion.append(np.sqrt(np.mean(step**2)))
            ext = _extent(mesh)  # [K', D]
            extent0.append(ext[0])
            mesh_change.append(_relative_change(ext))
            pc, idx = encoder_cloud(rec["pc_pos"], stats, a.frame_stride, a.points_per_frame)
            types = np.take_along_axis(rec["pc_type"][:: a.frame_stride], idx.numpy(), axis=1)
            obj = [f[t == OBJECT_POINT] for f, t in zip(pc.numpy(), types, strict=True)]
            cloud_change.append(_relative_change(np.stack([_extent(o[None])[0] for o in obj])))
            d = torch.cdist(pc, pc) + torch.eye(pc.shape[1], dtype=pc.dtype) * 1e9
            spacing.append(d.min(dim=-1).values.median().item())
            params.append(np.asarray(store.params(task), dtype=float))
    p = np.stack(params)
    mesh_change, cloud_change = np.stack(mesh_change), np.stack(cloud_change)
    h = float(np.median(spacing))
    n, dim = mesh_change.shape
    print(
        f"{a.scene} ({a.preset}): {n} trajectories of {store.n_tasks} tasks; encoder clouds "
        f"of {a.points_per_frame} points, observed frames at stride {a.frame_stride}"
    )
    print(f"  median nearest-neighbour spacing {h:.4f} (normalised units)")
    print(f"  object motion between encoder frames (mesh): RMS {np.mean(motion):.4f}")
    for axis in range(dim):
        for label, change in (("mesh", mesh_change), ("cloud", cloud_change)):
            c = change[:, axis]
            corr = ", ".join(
                f"{nm} {np.corrcoef(p[:, i], c)[0, 1]:+.2f}" for i, nm in enumerate(names)
            )
            print(
                f"  axis {axis} extent change ({label}): median |{np.median(np.abs(c)):.1%}|, "
                f"correlation with {corr}"
            )
    mean_extent = np.mean(extent0, axis=0)  # the object's extent at its first observed frame
    for i, nm in enumerate(names):
        parts = []
        for axis in range(dim):
            s = _explained_std(p[:, i], mesh_change[:, axis]) * mean_extent[axis]
            parts.append(f"axis {axis} {s:.4f} ({s / h:.2f} spacings)")
        print(f"  extent change explained by {nm} (std across trajectories): {', '.join(parts)}")


if __name__ == "__main__":
    main()
