"""The ball: colour segmentation with neighbourhood smoothing, and a fit of a sphere of
known diameter to its points."""

from __future__ import annotations

import numpy as np
from scipy.optimize import least_squares
from scipy.spatial import cKDTree


def hsv(rgb: np.ndarray) -> np.ndarray:
    """Hue (degrees), saturation and value (in [0, 1]) of colours ``rgb`` [P, 3] in [0, 1]."""
    rgb = np.clip(np.asarray(rgb, dtype=np.float64), 0.0, 1.0)
    hi, lo = rgb.max(1), rgb.min(1)
    span = hi - lo
    safe = np.where(span > 0, span, 1.0)
    r, g, b = rgb.T
    h = np.where(
        hi == r, (g - b) / safe % 6.0, np.where(hi == g, (b - r) / safe + 2, (r - g) / safe + 4)
    )
    h = np.where(span > 0, 60.0 * h, 0.0)
    s = np.where(hi > 0, span / np.where(hi > 0, hi, 1.0), 0.0)
    return np.stack([h, s, hi], axis=1)


def colour_labels(
    points: np.ndarray,
    rgb: np.ndarray,
    hue: tuple[float, float] = (-20.0, 20.0),
    min_saturation: float = 0.45,
    min_value: float = 0.12,
    neighbours: int = 8,
    iterations: int = 5,
) -> np.ndarray:
    """Mask [P] of the points whose colour lies in the ball's hue interval (degrees; may wrap
    through 0) with enough saturation and value, then smoothed: each round, a point's label
    is the vote of its own colour test and its ``neighbours`` nearest points' labels."""
    c = hsv(rgb)
    h = (c[:, 0] - hue[0]) % 360.0
    own = (h <= (hue[1] - hue[0]) % 360.0) & (c[:, 1] >= min_saturation) & (c[:, 2] >= min_value)
    label = own.copy()
    k = min(neighbours + 1, len(points))
    if k < 2 or iterations < 1:
        return label
    _, nbr = cKDTree(points).query(points, k=k)
    nbr = nbr[:, 1:]
    for _ in range(iterations):
        vote = (own.astype(float) + label[nbr].sum(1)) / (1 + nbr.shape[1])
        new = vote > 0.5
        if np.array_equal(new, label):
            break
        label = new
    return label


def fit_sphere_centre(
    points: np.ndarray, radius: float, viewpoint: np.ndarray | None = None
) -> tuple[np.ndarray, float]:
    """Centre [3] of the sphere of known ``radius`` through ``points`` [P, 3] (robust least
    squares on |p - c| - r) and the RMS residual. A camera sees the near half, so the start
    lies half a radius behind the points' centroid, away from ``viewpoint``."""
    points = np.asarray(points, dtype=np.float64)
    if len(points) < 4:
        raise ValueError(f"a sphere fit needs at least 4 points, got {len(points)}")
    start = points.mean(0)
    if viewpoint is not None:
        away = start - np.asarray(viewpoint, dtype=np.float64)
        start = start + 0.5 * radius * away / max(np.linalg.norm(away), 1e-12)
    fit = least_squares(
        lambda c: np.linalg.norm(points - c, axis=1) - radius,
        start,
        loss="soft_l1",
        f_scale=0.1 * radius,
    )
    rms = float(np.sqrt(np.mean(fit.fun**2)))
    return fit.x, rms
