"""Signed distance to a closed 2D boundary given as segments, and SDF query sampling.

The boundary may have several loops (holes, several components); inside is decided by the
even-odd rule, so segment orientation does not matter.
"""

from __future__ import annotations

import numpy as np

_CHUNK = 1 << 20  # max query x segment pairs held at once (memory bound)


def signed_distance_2d(query: np.ndarray, seg_a: np.ndarray, seg_b: np.ndarray) -> np.ndarray:
    """Exact signed distance of ``query`` [Q, 2] to the boundary ``seg_a -> seg_b`` [S, 2] -> [Q].

    Negative inside. Inside = odd number of boundary crossings of the ray from the query
    towards +x (half-open rule on y, so a ray through a shared vertex counts once).
    """
    q = np.asarray(query, dtype=np.float64)
    a = np.asarray(seg_a, dtype=np.float64)
    b = np.asarray(seg_b, dtype=np.float64)
    if len(a) == 0:
        raise ValueError("boundary has no segments")
    e = b - a
    len2 = np.maximum((e * e).sum(1), 1e-300)  # degenerate segments act as points
    out = np.empty(len(q))
    step = max(1, _CHUNK // len(a))
    for q0 in range(0, len(q), step):
        qx, qy = q[q0 : q0 + step, 0:1], q[q0 : q0 + step, 1:2]  # [q, 1]
        wx, wy = qx - a[:, 0], qy - a[:, 1]  # [q, S]
        u = np.clip((wx * e[:, 0] + wy * e[:, 1]) / len2, 0.0, 1.0)
        dist2 = (wx - u * e[:, 0]) ** 2 + (wy - u * e[:, 1]) ** 2
        dist = np.sqrt(dist2.min(axis=1))
        # Even-odd: segment straddles the query's y (half-open) and crosses right of it.
        straddle = (a[:, 1] > qy) != (b[:, 1] > qy)
        with np.errstate(divide="ignore", invalid="ignore"):
            x_cross = a[:, 0] + (qy - a[:, 1]) * e[:, 0] / e[:, 1]
        inside = (np.count_nonzero(straddle & (x_cross > qx), axis=1) % 2) == 1
        out[q0 : q0 + step] = np.where(inside, -dist, dist)
    return out


def sample_sdf_queries(
    rng: np.random.Generator,
    seg_a: np.ndarray,
    seg_b: np.ndarray,
    box_min: np.ndarray,
    box_max: np.ndarray,
    n: int,
    near_fraction: float = 2.0 / 3.0,
    *,
    near_sigma: float,
) -> np.ndarray:
    """SDF query points [n, 2]: ``round(n * near_fraction)`` near the boundary, rest uniform.

    Near points are uniform along the boundary by arc length plus an isotropic Gaussian
    offset of std ``near_sigma`` (they may leave the box slightly; the SDF is defined
    everywhere). The others are uniform in the box ``box_min``..``box_max`` [2].
    """
    a = np.asarray(seg_a, dtype=np.float64)
    b = np.asarray(seg_b, dtype=np.float64)
    lo = np.asarray(box_min, dtype=np.float64)
    hi = np.asarray(box_max, dtype=np.float64)
    n_near = int(round(n * near_fraction))
    lengths = np.linalg.norm(b - a, axis=1)
    if n_near > 0 and lengths.sum() <= 0:
        raise ValueError("boundary has zero length")
    seg = rng.choice(len(a), size=n_near, p=lengths / lengths.sum()) if n_near else np.zeros(0, int)
    u = rng.random((n_near, 1))
    near = a[seg] + u * (b[seg] - a[seg]) + near_sigma * rng.standard_normal((n_near, 2))
    far = lo + (hi - lo) * rng.random((n - n_near, 2))
    return np.concatenate([near, far])
