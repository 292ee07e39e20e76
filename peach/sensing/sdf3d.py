"""Signed distance to a (possibly open) triangle surface in 3D, and SDF targets per frame.

The objects of the 3D scenes are open surfaces (a sheet, a membrane), so "inside" is a side,
not a volume: the side opposite to the face normals counts as inside (negative). With the
normals of a sheet oriented up (+z), its underside is inside, as in the paper.

Sign near edges and vertices: the distance is exact (closest point over all triangles); the
sign is that of ``(q - c) . n`` with ``c`` the closest point and ``n`` the angle-weighted
pseudo-normal of the feature ``c`` lies on (the face normal inside a face, the sum of the
adjacent face normals on an edge, the angle-weighted sum of the incident face normals at a
vertex; Baerentzen and Aanaes, 2005). Unlike the normal of whichever triangle happens to win a
distance tie, this gives the same side for every triangle sharing the closest edge or vertex.
Beyond the open rim the closest point lies on a boundary edge or vertex and the sign is the
side of that feature's pseudo-normal plane, so an open surface's SDF jumps from -d to +d
across the surface's tangential continuation beyond its rim (an open surface has no inside;
points exactly on that continuation, and on the surface, count as outside).
"""

from __future__ import annotations

import numpy as np

_CHUNK = 1 << 18  # max query x triangle pairs held at once (memory bound)

# closest-feature codes: 0 face interior; 1, 2, 3 vertex a, b, c; 4, 5, 6 edge ab, bc, ca
_INTERIOR, _VA, _VB, _VC, _EAB, _EBC, _ECA = range(7)


def closest_point_triangles(
    p: np.ndarray, a: np.ndarray, b: np.ndarray, c: np.ndarray
) -> tuple[np.ndarray, np.ndarray]:
    """Closest points of ``p`` on triangles ``a, b, c``, all [..., 3] (broadcast, e.g. p
    [Q, 1, 3] against [1, F, 3], or paired rows [M, 3]).

    Returns the closest points [..., 3] and the closest-feature code [...] int8.
    """
    v, w, code = closest_point_barycentric(p, a, b, c)
    return a + v[..., None] * (b - a) + w[..., None] * (c - a), code


def closest_point_barycentric(
    p: np.ndarray, a: np.ndarray, b: np.ndarray, c: np.ndarray
) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Barycentric weights ``v, w`` [...] (of ``b`` and ``c``; ``a`` has 1 - v - w) of the
    closest points of ``p`` on triangles ``a, b, c`` (shapes as in
    :func:`closest_point_triangles`), and the closest-feature code [...] int8.

    Region test of Ericson, Real-Time Collision Detection, 5.1.5, vectorised.
    """
    ab, ac = b - a, c - a
    ap, bp, cp = p - a, p - b, p - c

    def dot(x: np.ndarray, y: np.ndarray) -> np.ndarray:
        return np.einsum("...k,...k->...", x, y)

    d1, d2 = dot(ab, ap), dot(ac, ap)
    d3, d4 = dot(ab, bp), dot(ac, bp)
    d5, d6 = dot(ab, cp), dot(ac, cp)
    va, vb, vc = d3 * d6 - d5 * d4, d5 * d2 - d1 * d6, d1 * d4 - d3 * d2
    with np.errstate(divide="ignore", invalid="ignore"):
        denom = va + vb + vc
        v_in, w_in = vb / denom, vc / denom
        t_ab = d1 / (d1 - d3)
        t_ca = d2 / (d2 - d6)
        t_bc = (d4 - d3) / ((d4 - d3) + (d5 - d6))
    # barycentric weights (of b and c) per region; applied in reverse order of Ericson's
    # early returns so that the first matching region wins
    v, w = v_in, w_in
    code = np.full(d1.shape, _INTERIOR, dtype=np.int8)
    regions = [
        ((va <= 0) & (d4 - d3 >= 0) & (d5 - d6 >= 0), 1 - t_bc, t_bc, _EBC),
        ((vb <= 0) & (d2 >= 0) & (d6 <= 0), 0.0, t_ca, _ECA),
        ((d6 >= 0) & (d5 <= d6), 0.0, 1.0, _VC),
        ((vc <= 0) & (d1 >= 0) & (d3 <= 0), t_ab, 0.0, _EAB),
        ((d3 >= 0) & (d4 <= d3), 1.0, 0.0, _VB),
        ((d1 <= 0) & (d2 <= 0), 0.0, 0.0, _VA),
    ]
    for mask, rv, rw, rc in regions:
        v = np.where(mask, rv, v)
        w = np.where(mask, rw, w)
        code = np.where(mask, np.int8(rc), code)
    return v, w, code


class _Topology:
    """Edge numbering of a triangle list ``faces`` [F, 3] (fixed over a trajectory)."""

    def __init__(self, faces: np.ndarray):
        self.faces = np.asarray(faces, dtype=np.int64).reshape(-1, 3)
        local = self.faces[:, [0, 1, 1, 2, 2, 0]].reshape(-1, 3, 2)  # ab, bc, ca
        key = np.sort(local, axis=2).reshape(-1, 2)
        _, inv = np.unique(key, axis=0, return_inverse=True)
        self.face_edges = inv.reshape(-1, 3)  # [F, 3] edge id of ab, bc, ca
        self.n_edges = int(inv.max()) + 1 if inv.size else 0

    def pseudo_normals(self, x: np.ndarray) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """Face [F, 3], edge [E, 3] and vertex [V, 3] pseudo-normals at positions ``x`` [V, 3]."""
        tri = x[self.faces]  # [F, 3, 3]
        n = np.cross(tri[:, 1] - tri[:, 0], tri[:, 2] - tri[:, 0])
        n /= np.maximum(np.linalg.norm(n, axis=1, keepdims=True), 1e-300)
        edge_n = np.zeros((self.n_edges, 3))
        for k in range(3):
            np.add.at(edge_n, self.face_edges[:, k], n)
        # interior angle of each triangle at each of its corners
        e1 = np.roll(tri, -1, axis=1) - tri
        e2 = np.roll(tri, 1, axis=1) - tri
        cosang = (e1 * e2).sum(2) / np.maximum(
            np.linalg.norm(e1, axis=2) * np.linalg.norm(e2, axis=2), 1e-300
        )
        ang = np.arccos(np.clip(cosang, -1.0, 1.0))  # [F, 3]
        vert_n = np.zeros((len(x), 3))
        for k in range(3):
            np.add.at(vert_n, self.faces[:, k], ang[:, k : k + 1] * n)
        return n, edge_n, vert_n


def signed_distance_3d(
    query: np.ndarray, vertices: np.ndarray, faces: np.ndarray, _topo: _Topology | None = None
) -> np.ndarray:
    """Signed distance of ``query`` [Q, 3] to the triangles ``faces`` [F, 3] of ``vertices``
    [V, 3] -> [Q] (m); negative on the side opposite to the face normals (see module doc)."""
    q = np.asarray(query, dtype=np.float64).reshape(-1, 3)
    x = np.asarray(vertices, dtype=np.float64)
    topo = _topo if _topo is not None else _Topology(faces)
    if len(topo.faces) == 0:
        raise ValueError("surface has no triangles")
    face_n, edge_n, vert_n = topo.pseudo_normals(x)
    tri = x[topo.faces]  # [F, 3, 3]
    centre = tri.mean(1)
    reach = np.linalg.norm(tri - centre[:, None], axis=2).max(1)  # [F]
    used = x[np.unique(topo.faces)]  # vertices of other bodies must not set the bound
    out = np.empty(len(q))
    step = max(1, _CHUNK // max(len(topo.faces), len(x)))
    for q0 in range(0, len(q), step):
        p = q[q0 : q0 + step]
        # Exact search over candidates only: a triangle can hold the closest point only if
        # its bounding sphere comes closer than the nearest vertex (an upper bound).
        upper = np.sqrt(((p[:, None] - used[None]) ** 2).sum(2).min(1))  # [q]
        lower = np.sqrt(((p[:, None] - centre[None]) ** 2).sum(2)) - reach  # [q, F]
        cq, cf = np.nonzero(lower <= upper[:, None] * (1 + 1e-9) + 1e-12)
        cp, code = closest_point_triangles(p[cq], tri[cf, 0], tri[cf, 1], tri[cf, 2])
        d2 = ((cp - p[cq]) ** 2).sum(1)
        d2 = np.where(np.isfinite(d2), d2, np.inf)  # degenerate triangles never win
        order = np.lexsort((d2, cq))
        first = order[np.unique(cq[order], return_index=True)[1]]  # best candidate per query
        best, cb, kb = cf[first], cp[first], code[first]
        fb = topo.faces[best]
        pn = face_n[best].copy()
        vert = (kb >= _VA) & (kb <= _VC)
        pn[vert] = vert_n[fb[vert, kb[vert] - _VA]]
        edge = kb >= _EAB
        pn[edge] = edge_n[topo.face_edges[best[edge], kb[edge] - _EAB]]
        dist = np.sqrt(d2[first])
        side = ((p - cb) * pn).sum(1)
        out[q0 : q0 + step] = np.where(side < 0, -dist, dist)
    return out


def sample_sdf_queries_3d(
    rng: np.random.Generator,
    vertices: np.ndarray,
    faces: np.ndarray,
    box_min: np.ndarray,
    box_max: np.ndarray,
    n: int,
    near_fraction: float = 2.0 / 3.0,
    *,
    near_sigma: float,
) -> np.ndarray:
    """SDF query points [n, 3]: ``round(n * near_fraction)`` near the surface, rest uniform.

    Near points are uniform on the surface by area plus an isotropic Gaussian offset of std
    ``near_sigma`` (they may leave the box slightly; the SDF is defined everywhere). The
    others are uniform in the box ``box_min``..``box_max`` [3].
    """
    x = np.asarray(vertices, dtype=np.float64)
    tri = x[np.asarray(faces, dtype=np.int64).reshape(-1, 3)]
    lo = np.asarray(box_min, dtype=np.float64)
    hi = np.asarray(box_max, dtype=np.float64)
    if lo.shape != (3,) or hi.shape != (3,) or np.any(hi <= lo):
        raise ValueError(f"SDF box must be box_min < box_max, each [3]; got {lo}, {hi}")
    n_near = int(round(n * near_fraction))
    area = 0.5 * np.linalg.norm(np.cross(tri[:, 1] - tri[:, 0], tri[:, 2] - tri[:, 0]), axis=1)
    if n_near > 0 and area.sum() <= 0:
        raise ValueError("surface has zero area")
    f = rng.choice(len(tri), size=n_near, p=area / area.sum()) if n_near else np.zeros(0, int)
    # uniform point in a triangle: fold the unit square onto the lower-left half
    r = rng.random((n_near, 2))
    fold = r.sum(1) > 1
    r[fold] = 1 - r[fold]
    t = tri[f]
    near = t[:, 0] + r[:, :1] * (t[:, 1] - t[:, 0]) + r[:, 1:] * (t[:, 2] - t[:, 0])
    near += near_sigma * rng.standard_normal((n_near, 3))
    far = lo + (hi - lo) * rng.random((n - n_near, 3))
    return np.concatenate([near, far])


def sdf_targets_3d(
    mesh_pos: np.ndarray,
    object_faces: np.ndarray,
    pc_frames: np.ndarray,
    n_queries: int,
    box_min: np.ndarray,
    box_max: np.ndarray,
    near_sigma: float,
    rng: np.random.Generator,
) -> tuple[np.ndarray, np.ndarray]:
    """SDF queries and values w.r.t. the deformable object only, at each observed frame.

    ``mesh_pos`` [T, N, 3], ``object_faces`` [F, 3] node indices (their orientation fixes the
    outside, see the module doc), ``pc_frames`` [K]. Returns sdf_query float32 [K, Q, 3]
    (near-surface queries first, see ``sample_sdf_queries_3d``) and sdf_value float32 [K, Q]
    (m, negative inside).
    """
    topo = _Topology(object_faces)
    frames = np.asarray(pc_frames)
    sdf_query = np.empty((len(frames), n_queries, 3), dtype=np.float32)
    sdf_value = np.empty((len(frames), n_queries), dtype=np.float32)
    for k, fr in enumerate(frames):
        pos = np.asarray(mesh_pos[fr], dtype=np.float64)
        q = sample_sdf_queries_3d(
            rng, pos, topo.faces, box_min, box_max, n_queries, near_sigma=near_sigma
        ).astype(np.float32)
        # value computed at the stored (float32) query so file contents are self-consistent
        sdf_query[k] = q
        sdf_value[k] = signed_distance_3d(q, pos, topo.faces, _topo=topo)
    return sdf_query, sdf_value
