"""Virtual 2D camera: a fan of rays from a point in the plane, cast against line segments.

Bodies are given by their boundary segments; all bodies are cast together so that one body
occludes another. Several cameras can be combined (hits concatenated) to see around objects.
"""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass

import numpy as np

_EPS = 1e-12
_CHUNK = 1 << 20  # max ray x segment pairs held at once (memory bound)


def _cross(ax: np.ndarray, ay: np.ndarray, bx: np.ndarray, by: np.ndarray) -> np.ndarray:
    return ax * by - ay * bx


def cast_rays_2d(
    seg_a: np.ndarray,
    seg_b: np.ndarray,
    seg_label: np.ndarray,
    origin: np.ndarray,
    directions: np.ndarray,
) -> tuple[np.ndarray, np.ndarray]:
    """Nearest hit of each ray ``origin + t * dir`` (t > 0) on segments ``seg_a -> seg_b``.

    Shapes: seg_a, seg_b [S, 2], seg_label [S], origin [2], directions [R, 2] (need not be unit).
    Returns hits [H, 2] float64 and the label of the hit segment [H] (H <= R, rays in input
    order; rays that hit nothing are dropped).
    """
    seg_a = np.asarray(seg_a, dtype=np.float64)
    seg_b = np.asarray(seg_b, dtype=np.float64)
    seg_label = np.asarray(seg_label)
    o = np.asarray(origin, dtype=np.float64)
    dirs = np.asarray(directions, dtype=np.float64)
    if len(seg_a) == 0 or len(dirs) == 0:
        return np.zeros((0, 2)), seg_label[:0]
    # Solve o + t d = a + u e with e = b - a, w = a - o: t = (w x e) / (d x e), u = (w x d) / (d x e).
    ex, ey = (seg_b - seg_a).T
    wx, wy = (seg_a - o).T
    w_e = _cross(wx, wy, ex, ey)  # [S]
    best_t = np.full(len(dirs), np.inf)
    best_s = np.zeros(len(dirs), dtype=np.int64)
    step = max(1, _CHUNK // len(seg_a))
    for r0 in range(0, len(dirs), step):
        dx, dy = dirs[r0 : r0 + step, 0:1], dirs[r0 : r0 + step, 1:2]  # [r, 1]
        denom = _cross(dx, dy, ex, ey)  # [r, S]
        with np.errstate(divide="ignore", invalid="ignore"):
            t = w_e / denom
            u = _cross(wx, wy, dx, dy) / denom
        # Parallel rays (denom ~ 0) never count; they would graze the segment edge-on.
        ok = (np.abs(denom) > _EPS) & (t > _EPS) & (u >= 0.0) & (u <= 1.0)
        t = np.where(ok, t, np.inf)
        s = np.argmin(t, axis=1)
        best_s[r0 : r0 + step] = s
        best_t[r0 : r0 + step] = t[np.arange(len(s)), s]
    hit = np.isfinite(best_t)
    hits = o + best_t[hit, None] * dirs[hit]
    return hits, seg_label[best_s[hit]]


@dataclass(frozen=True)
class Camera2D:
    """A camera in the plane: rays fan out symmetrically around the view direction.

    ``fov_deg`` >= 360 gives an all-round sensor (no duplicated ray at +-180 degrees).
    """

    position: tuple[float, float]
    look_at: tuple[float, float]
    fov_deg: float = 90.0
    n_rays: int = 4096

    def rays(self, rng: np.random.Generator | None = None) -> np.ndarray:
        """Unit ray directions [n_rays, 2]; with ``rng``, the fan is shifted by a random
        fraction of one angular step, so repeated frames do not sample the same surface spots."""
        view = np.subtract(self.look_at, self.position, dtype=np.float64)
        if not np.any(view):
            raise ValueError("camera position and look_at coincide")
        centre = np.arctan2(view[1], view[0])
        fov = np.deg2rad(min(self.fov_deg, 360.0))
        n = self.n_rays
        if n < 1:
            raise ValueError(f"n_rays must be >= 1, got {n}")
        if n == 1:
            return np.array([[np.cos(centre), np.sin(centre)]])
        step = fov / n if self.fov_deg >= 360.0 else fov / (n - 1)
        angles = centre - 0.5 * fov + step * np.arange(n)
        if rng is not None:
            angles = angles + step * (rng.random() - 0.5)
        return np.stack([np.cos(angles), np.sin(angles)], axis=1)


def cast_cameras_2d(
    seg_a: np.ndarray,
    seg_b: np.ndarray,
    seg_label: np.ndarray,
    cameras: Sequence[Camera2D],
    rng: np.random.Generator | None = None,
) -> tuple[np.ndarray, np.ndarray]:
    """Hits of several cameras, concatenated in camera order: hits [H, 2], labels [H]."""
    results = [
        cast_rays_2d(seg_a, seg_b, seg_label, np.asarray(cam.position), cam.rays(rng))
        for cam in cameras
    ]
    if not results:
        return np.zeros((0, 2)), np.asarray(seg_label)[:0]
    return np.concatenate([h for h, _ in results]), np.concatenate([lab for _, lab in results])
