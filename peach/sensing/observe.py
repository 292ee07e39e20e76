"""The observation loop shared by 2D and 3D scenes: cast every camera at each observed frame,
then FPS-downsample the hits to a fixed cloud size."""

from __future__ import annotations

from collections.abc import Callable

import numpy as np

from peach.sensing.fps import farthest_point_sample

# (frame positions [N, D], elements [E, k] node indices, labels [E], rng) -> hits, labels
Caster = Callable[[np.ndarray, np.ndarray, np.ndarray, np.random.Generator | None], tuple]


def element_labels(bodies, width: int) -> tuple[np.ndarray, np.ndarray]:
    """All bodies' elements ``[E, width]`` (boundary edges in 2D, triangles in 3D) and the
    label of each ``[E]`` (0 object, 1 collider)."""
    elems = [np.asarray(e, dtype=np.int64).reshape(-1, width) for e, _ in bodies]
    labels = [
        np.full(len(e), lab, dtype=np.int8) for e, (_, lab) in zip(elems, bodies, strict=True)
    ]
    return np.concatenate(elems), np.concatenate(labels)


def observe_frames(
    mesh_pos: np.ndarray,
    elements: np.ndarray,
    labels: np.ndarray,
    cast: Caster,
    n_points: int,
    every: int,
    rng: np.random.Generator | None,
) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Clouds of frames 0, every, 2*every, ... (< T) of ``mesh_pos`` [T, N, D]: pc_pos float32
    [K, P, D], pc_type int8 [K, P], pc_frames int32 [K]. The FPS starts at a random hit per
    frame when ``rng`` is given (else at the first); fewer hits than ``n_points`` repeat."""
    if every < 1:
        raise ValueError(f"every must be >= 1, got {every}")
    if n_points < 1:
        raise ValueError(f"n_points must be >= 1, got {n_points}")
    d = mesh_pos.shape[-1]
    frames = np.arange(0, len(mesh_pos), every, dtype=np.int32)
    pc_pos = np.empty((len(frames), n_points, d), dtype=np.float32)
    pc_type = np.empty((len(frames), n_points), dtype=np.int8)
    for k, f in enumerate(frames):
        hits, hit_lab = cast(mesh_pos[f], elements, labels, rng)
        if len(hits) == 0:
            raise ValueError(f"frame {f}: no camera ray hits any body; check camera placement")
        start = int(rng.integers(len(hits))) if rng is not None else 0
        idx = farthest_point_sample(hits, n_points, start=start)
        pc_pos[k] = hits[idx]
        pc_type[k] = hit_lab[idx]
    return pc_pos, pc_type, frames
