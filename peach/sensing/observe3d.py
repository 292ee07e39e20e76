"""Sensing of 3D mesh trajectories: point clouds from virtual pinhole cameras."""

from __future__ import annotations

from collections.abc import Sequence

import numpy as np

from peach.sensing.observe import element_labels, observe_frames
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
    faces, labels = element_labels(bodies, 3)

    def cast(pos, f, lab, r):
        return cast_cameras_3d(pos, f, lab, cameras, r)

    return observe_frames(mesh_pos, faces, labels, cast, n_points, every, rng)
