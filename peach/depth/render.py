"""A virtual RGB-D sensor: ray-cast depth and colour images of labelled triangle bodies, with
the artefacts of a stereo depth camera (test data for the depth pipeline without a lab).

Artefacts (:class:`DepthNoise`): depth noise growing with the square of the distance (stereo:
sigma_z = z^2 sigma_d / (f b)), no depth at grazing angles, mixed ("flying") or missing
pixels at depth edges, a few random holes, quantisation to ``depth_scale``, colour noise.
"""

from __future__ import annotations

from collections.abc import Callable
from dataclasses import dataclass

import numpy as np
from scipy import ndimage

from peach.depth.camera import DepthCamera
from peach.sensing.raycast3d import ray_intersector


@dataclass(frozen=True)
class DepthNoise:
    """Sensor artefacts; :meth:`none` gives a perfect sensor (quantisation kept)."""

    baseline: float = 0.063  # m, stereo baseline (a ZED Mini's)
    disparity_sigma: float = 0.15  # px, disparity noise
    max_incidence_deg: float = 80.0  # no depth beyond this angle to the surface normal
    edge_jump: float = 0.02  # m, a depth step that makes a pixel an edge pixel
    edge_drop: float = 0.5  # probability that an edge pixel is missing (else it is mixed)
    missing: float = 0.005  # fraction of pixels missing at random
    depth_scale: float = 0.001  # m per stored unit (uint16 millimetres)
    colour_sigma: float = 4.0  # colour noise, of 255

    @classmethod
    def none(cls) -> DepthNoise:
        return cls(
            disparity_sigma=0.0,
            max_incidence_deg=90.0,
            edge_jump=np.inf,
            edge_drop=0.0,
            missing=0.0,
            colour_sigma=0.0,
        )


@dataclass
class RGBDFrame:
    depth: np.ndarray  # [H, W] uint16, units of ``depth_scale`` (0 = no depth)
    rgb: np.ndarray  # [H, W, 3] uint8
    body: np.ndarray  # [H, W] int: index of the body hit (-1: none); ground truth only


def render_rgbd(
    vertices: np.ndarray,
    faces: np.ndarray,
    face_body: np.ndarray,
    albedo: Callable[[np.ndarray, np.ndarray], np.ndarray],
    camera: DepthCamera,
    pose: np.ndarray,
    noise: DepthNoise,
    rng: np.random.Generator,
) -> RGBDFrame:
    """Depth and colour of the triangles ``faces`` [F, 3] of ``vertices`` [V, 3] seen by
    ``camera`` at ``pose`` (world-from-camera [4, 4]). ``face_body`` [F] names each face's
    body; ``albedo(points [P, 3], face [P]) -> [P, 3]`` in [0, 1] colours the hit points.
    Shading is Lambertian under a light at the camera."""
    H, W = camera.height, camera.width
    R, o = np.asarray(pose[:3, :3], float), np.asarray(pose[:3, 3], float)
    d = camera.pixel_rays().reshape(-1, 3) @ R.T
    unit = d / np.linalg.norm(d, axis=1, keepdims=True)
    search = ray_intersector(np.asarray(vertices, float), np.asarray(faces, np.int64))
    tri, ray, loc = search.intersects_id(
        np.broadcast_to(o, unit.shape), unit, multiple_hits=False, return_locations=True
    )
    tri, ray = np.asarray(tri, np.int64), np.asarray(ray, np.int64)
    v = np.asarray(vertices, float)[np.asarray(faces)[tri]]
    n = np.cross(v[:, 1] - v[:, 0], v[:, 2] - v[:, 0])
    n /= np.maximum(np.linalg.norm(n, axis=1, keepdims=True), 1e-300)
    cos = np.abs((n * unit[ray]).sum(1))

    z = np.full(H * W, np.nan)
    z[ray] = (np.asarray(loc) - o) @ R[:, 2]
    body = np.full(H * W, -1, dtype=np.int64)
    body[ray] = np.asarray(face_body)[tri]
    colour = np.zeros((H * W, 3))
    colour[ray] = albedo(np.asarray(loc), tri) * (0.25 + 0.75 * cos)[:, None]
    if noise.colour_sigma > 0:
        colour += rng.normal(0.0, noise.colour_sigma / 255.0, colour.shape)
    rgb = np.clip(np.round(colour * 255.0), 0, 255).astype(np.uint8).reshape(H, W, 3)

    grazing = np.zeros(H * W, bool)
    grazing[ray] = cos < np.cos(np.deg2rad(noise.max_incidence_deg))
    z[grazing] = np.nan
    z = _edges(z.reshape(H, W), noise, rng).reshape(-1)
    valid = np.isfinite(z)
    if noise.disparity_sigma > 0:
        sigma = z[valid] ** 2 * noise.disparity_sigma / (camera.fx * noise.baseline)
        z[valid] += rng.normal(0.0, 1.0, int(valid.sum())) * sigma
    if noise.missing > 0:
        z[rng.random(H * W) < noise.missing] = np.nan
    units = np.where(np.isfinite(z), np.round(z / noise.depth_scale), 0)
    depth = np.clip(units, 0, np.iinfo(np.uint16).max).astype(np.uint16).reshape(H, W)
    return RGBDFrame(depth, rgb, body.reshape(H, W))


def _edges(z: np.ndarray, noise: DepthNoise, rng: np.random.Generator) -> np.ndarray:
    """Edge pixels (a 3 x 3 depth range above ``edge_jump``) dropped or mixed toward the far
    side of the step, as stereo matching does across occlusion boundaries."""
    if not np.isfinite(noise.edge_jump):
        return z
    valid = np.isfinite(z)
    hi = ndimage.maximum_filter(np.where(valid, z, -np.inf), size=3)
    lo = ndimage.minimum_filter(np.where(valid, z, np.inf), size=3)
    edge = valid & (hi - lo > noise.edge_jump)
    out = z.copy()
    k = int(edge.sum())
    drop = rng.random(k) < noise.edge_drop
    mixed = z[edge] + rng.random(k) * (hi[edge] - z[edge])
    out[edge] = np.where(drop, np.nan, mixed)
    return out
