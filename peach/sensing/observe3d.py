"""Sensing of 3D mesh trajectories: point clouds from virtual pinhole cameras."""

from __future__ import annotations

from collections.abc import Sequence

import numpy as np

from peach.sensing.fps import farthest_point_sample
from peach.sensing.raycast3d import Camera3D, cast_cameras_3d


def observe_3d(
    mesh_pos: np.ndarray,
    bodies: Sequence[tuple[np.ndarray, int]],
    cameras: Sequence[Camera3D],
    n_points: int,
    every: int = 2,
    rng: np.random.Generator | None = None,
) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Point clouds of frames 0, every, 2*every, ... (< T) of ``mesh_pos`` [T, N, 3].

    ``bodies``: (triangles [F, 3] node indices, label) per body; label 0 object, 1 collider.
    All bodies are ray-cast together (they occlude each other) from every camera; the hits
    are FPS-downsampled to ``n_points`` (repeated when fewer hits). ``rng`` jitters the pixel
    grids and the FPS start per frame (None: fixed grids, start 0).
    Returns pc_pos float32 [K, P, 3], pc_type int8 [K, P], pc_frames int32 [K].
    """
    mesh_pos = np.asarray(mesh_pos)
    if mesh_pos.ndim != 3 or mesh_pos.shape[2] != 3:
        raise ValueError(f"mesh_pos must be [T, N, 3], got shape {mesh_pos.shape}")
    if every < 1:
        raise ValueError(f"every must be >= 1, got {every}")
    if n_points < 1:
        raise ValueError(f"n_points must be >= 1, got {n_points}")
    faces = np.concatenate([np.asarray(f, dtype=np.int64).reshape(-1, 3) for f, _ in bodies])
    labels = np.concatenate(
        [np.full(len(np.asarray(f).reshape(-1, 3)), lab, dtype=np.int8) for f, lab in bodies]
    )
    frames = np.arange(0, len(mesh_pos), every, dtype=np.int32)
    pc_pos = np.empty((len(frames), n_points, 3), dtype=np.float32)
    pc_type = np.empty((len(frames), n_points), dtype=np.int8)
    for k, fr in enumerate(frames):
        hits, hit_lab = cast_cameras_3d(mesh_pos[fr], faces, labels, cameras, rng)
        if len(hits) == 0:
            raise ValueError(f"frame {fr}: no camera ray hits any body; check camera placement")
        start = int(rng.integers(len(hits))) if rng is not None else 0
        idx = farthest_point_sample(hits, n_points, start=start)
        pc_pos[k] = hits[idx]
        pc_type[k] = hit_lab[idx]
    return pc_pos, pc_type, frames
