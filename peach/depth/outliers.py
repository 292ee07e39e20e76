"""Radius outlier removal: drop points with too few neighbours (stray and mixed pixels)."""

from __future__ import annotations

import numpy as np
from scipy.spatial import cKDTree


def radius_inliers(points: np.ndarray, radius: float, min_neighbours: int) -> np.ndarray:
    """Mask [P] of the ``points`` [P, 3] with at least ``min_neighbours`` other points within
    ``radius``."""
    points = np.asarray(points, dtype=np.float64)
    if len(points) == 0:
        return np.zeros(0, bool)
    counts = cKDTree(points).query_ball_point(points, radius, return_length=True)
    return np.asarray(counts) - 1 >= min_neighbours  # the point itself is counted
