"""Voxel-grid downsampling: one point per occupied voxel, the mean of its points."""

from __future__ import annotations

import numpy as np


def voxel_downsample(
    points: np.ndarray, size: float, *features: np.ndarray
) -> tuple[np.ndarray, ...]:
    """Mean of ``points`` [P, 3] (and of each ``features`` array [P, ...]) per occupied voxel
    of edge ``size``: (points [V, 3], *features [V, ...]), voxels in lexicographic order."""
    if size <= 0:
        raise ValueError(f"voxel size must be > 0, got {size}")
    points = np.asarray(points, dtype=np.float64)
    if len(points) == 0:
        return (points.reshape(0, 3), *(np.asarray(f, float)[:0] for f in features))
    keys = np.floor(points / size).astype(np.int64)
    _, inverse, counts = np.unique(keys, axis=0, return_inverse=True, return_counts=True)
    inverse = inverse.ravel()

    def mean(x: np.ndarray) -> np.ndarray:
        x = np.asarray(x, dtype=np.float64)
        flat = x.reshape(len(x), -1)
        out = np.zeros((len(counts), flat.shape[1]))
        np.add.at(out, inverse, flat)
        return (out / counts[:, None]).reshape((len(counts),) + x.shape[1:])

    return (mean(points), *(mean(f) for f in features))
