"""Sensing of 2D mesh trajectories: point clouds from virtual cameras and SDF targets."""

from __future__ import annotations

from collections.abc import Sequence

import numpy as np

from peach.sensing.observe import element_labels, observe_frames
from peach.sensing.raycast2d import Camera2D, cast_cameras_2d
from peach.sensing.sdf2d import sample_sdf_queries, signed_distance_2d


def observe_2d(
    mesh_pos: np.ndarray,
    bodies: Sequence[tuple[np.ndarray, int]],
    cameras: Sequence[Camera2D],
    n_points: int,
    every: int = 2,
    rng: np.random.Generator | None = None,
) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Point clouds of frames 0, every, 2*every, ... (< T) of ``mesh_pos`` [T, N, 2].

    ``bodies``: (boundary edges [E, 2] node indices, label) per body; label 0 object,
    1 collider. All bodies are ray-cast together (they occlude each other) from every
    camera; the hits are FPS-downsampled to ``n_points`` (repeated when fewer hits).
    ``rng`` jitters the ray fans and the FPS start per frame (None: fixed, start 0).
    Returns pc_pos float32 [K, P, 2], pc_type int8 [K, P], pc_frames int32 [K].
    """
    mesh_pos = np.asarray(mesh_pos)
    edges, labels = element_labels(bodies, 2)

    def cast(pos, e, lab, r):
        pos = pos.astype(np.float64)
        return cast_cameras_2d(pos[e[:, 0]], pos[e[:, 1]], lab, cameras, r)

    return observe_frames(mesh_pos, edges, labels, cast, n_points, every, rng)


def sdf_targets_2d(
    mesh_pos: np.ndarray,
    object_boundary_edges: np.ndarray,
    pc_frames: np.ndarray,
    n_queries: int,
    box_min: np.ndarray,
    box_max: np.ndarray,
    near_sigma: float,
    rng: np.random.Generator,
) -> tuple[np.ndarray, np.ndarray]:
    """SDF queries and values w.r.t. the deformable object only, at each observed frame.

    ``mesh_pos`` [T, N, 2], ``object_boundary_edges`` [E, 2] node indices, ``pc_frames`` [K].
    Returns sdf_query float32 [K, Q, 2] (near-surface queries first, see
    ``sample_sdf_queries``) and sdf_value float32 [K, Q] (m, negative inside).
    """
    edges = np.asarray(object_boundary_edges, dtype=np.int64)
    frames = np.asarray(pc_frames)
    sdf_query = np.empty((len(frames), n_queries, 2), dtype=np.float32)
    sdf_value = np.empty((len(frames), n_queries), dtype=np.float32)
    for k, f in enumerate(frames):
        pos = np.asarray(mesh_pos[f], dtype=np.float64)
        a, b = pos[edges[:, 0]], pos[edges[:, 1]]
        q = sample_sdf_queries(rng, a, b, box_min, box_max, n_queries, near_sigma=near_sigma)
        q = q.astype(np.float32)
        # Value computed at the stored (float32) query so file contents are self-consistent.
        sdf_query[k] = q
        sdf_value[k] = signed_distance_2d(q, a, b)
    return sdf_query, sdf_value
