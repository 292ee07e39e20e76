"""Virtual 3D pinhole cameras: one ray per pixel, first hits on a triangle soup.

All bodies are cast together (one soup of labelled triangles), so a near body occludes a far
one. The ray-triangle search uses Embree through trimesh (``embreex``) when available and
trimesh's numpy intersector otherwise; the hit point itself is recomputed in float64 from the
hit triangle's plane (Embree works in float32).
"""

from __future__ import annotations

import warnings
from collections.abc import Sequence
from dataclasses import dataclass

import numpy as np

_warned_no_embree = False


@dataclass(frozen=True)
class Camera3D:
    """A pinhole camera at ``position`` looking at ``look_at``; ``up`` fixes the roll.

    ``fov_deg`` is the vertical field of view; the horizontal one follows from the aspect
    ratio ``width / height`` (square pixels). One ray per pixel through its centre.
    """

    position: tuple[float, float, float]
    look_at: tuple[float, float, float]
    up: tuple[float, float, float] = (0.0, 0.0, 1.0)
    fov_deg: float = 60.0
    width: int = 160
    height: int = 120

    def rays(self, rng: np.random.Generator | None = None) -> np.ndarray:
        """Unit ray directions [height * width, 3] (row-major pixels).

        With ``rng`` the whole pixel grid is shifted by one random sub-pixel offset (in
        [-0.5, 0.5) pixels per axis), so repeated frames do not sample the same surface spots.
        """
        if self.width < 1 or self.height < 1:
            raise ValueError(f"camera width/height must be >= 1, got {self.width}x{self.height}")
        if not 0.0 < self.fov_deg < 180.0:
            raise ValueError(f"camera fov_deg must be in (0, 180), got {self.fov_deg}")
        fwd = np.subtract(self.look_at, self.position, dtype=np.float64)
        if not np.any(fwd):
            raise ValueError("camera position and look_at coincide")
        fwd /= np.linalg.norm(fwd)
        right = np.cross(fwd, np.asarray(self.up, dtype=np.float64))
        if np.linalg.norm(right) < 1e-9:
            raise ValueError("camera up vector is parallel to the view direction")
        right /= np.linalg.norm(right)
        up = np.cross(right, fwd)
        shift = rng.random(2) - 0.5 if rng is not None else np.zeros(2)
        half = np.tan(0.5 * np.deg2rad(self.fov_deg))
        # image-plane coordinates at unit distance: x to the right, y up
        x = (2.0 * (np.arange(self.width) + 0.5 + shift[0]) / self.width - 1.0) * half
        x *= self.width / self.height
        y = (1.0 - 2.0 * (np.arange(self.height) + 0.5 + shift[1]) / self.height) * half
        d = fwd + x[None, :, None] * right + y[:, None, None] * up  # [H, W, 3]
        d = d.reshape(-1, 3)
        return d / np.linalg.norm(d, axis=1, keepdims=True)


def ray_intersector(vertices: np.ndarray, faces: np.ndarray):
    """First-hit ray queries on the triangles ``faces`` of ``vertices``: Embree when
    available, trimesh's numpy intersector (with one warning) otherwise."""
    import trimesh
    import trimesh.ray

    global _warned_no_embree
    mesh = trimesh.Trimesh(vertices=vertices, faces=faces, process=False, validate=False)
    if trimesh.ray.has_embree:
        from trimesh.ray.ray_pyembree import RayMeshIntersector

        return RayMeshIntersector(mesh)
    if not _warned_no_embree:
        warnings.warn(
            "embreex is not installed: 3D ray casting falls back to trimesh's (slow) numpy "
            "intersector",
            RuntimeWarning,
            stacklevel=3,
        )
        _warned_no_embree = True
    from trimesh.ray.ray_triangle import RayMeshIntersector

    return RayMeshIntersector(mesh)


def cast_cameras_3d(
    vertices: np.ndarray,
    faces: np.ndarray,
    face_labels: np.ndarray,
    cameras: Sequence[Camera3D],
    rng: np.random.Generator | None = None,
) -> tuple[np.ndarray, np.ndarray]:
    """First hits of every camera's rays on the triangles ``faces`` [F, 3] of ``vertices`` [V, 3].

    ``face_labels`` [F] int8 labels each triangle (0 object, 1 collider). Returns hits [H, 3]
    float64 and their labels [H] int8, concatenated in camera order (rays that miss are
    dropped). ``rng`` jitters each camera's pixel grid (None: fixed grid).
    """
    v = np.asarray(vertices, dtype=np.float64)
    f = np.asarray(faces, dtype=np.int64).reshape(-1, 3)
    lab = np.asarray(face_labels, dtype=np.int8)
    if len(lab) != len(f):
        raise ValueError(f"face_labels has {len(lab)} entries for {len(f)} faces")
    if len(f) == 0 or not cameras:
        return np.zeros((0, 3)), np.zeros(0, np.int8)
    tri = v[f]  # [F, 3, 3]
    normal = np.cross(tri[:, 1] - tri[:, 0], tri[:, 2] - tri[:, 0])
    search = ray_intersector(v, f)
    hits, labels = [], []
    for cam in cameras:
        d = cam.rays(rng)
        o = np.broadcast_to(np.asarray(cam.position, dtype=np.float64), d.shape)
        index_tri, index_ray = search.intersects_id(o, d, multiple_hits=False)
        index_tri = np.asarray(index_tri, dtype=np.int64)
        index_ray = np.asarray(index_ray, dtype=np.int64)
        # hit point on the triangle's plane, in float64: t = (p0 - o).n / (d.n)
        n = normal[index_tri]
        dn = (d[index_ray] * n).sum(1)
        ok = np.abs(dn) > 1e-300
        t = ((tri[index_tri, 0] - o[index_ray]) * n).sum(1)[ok] / dn[ok]
        hits.append(o[index_ray[ok]] + t[:, None] * d[index_ray[ok]])
        labels.append(lab[index_tri[ok]])
    return np.concatenate(hits), np.concatenate(labels)
