"""Pinhole depth camera in OpenCV's convention: x right, y down, z forward (the optical axis).

``pose`` is the camera's pose in the scene frame (world-from-camera, [4, 4]); a pixel (u, v)
with depth z (along the optical axis) is the camera-frame point
((u - cx) z / fx, (v - cy) z / fy, z).
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np


def look_at_pose(
    position: tuple[float, float, float],
    look_at: tuple[float, float, float],
    up: tuple[float, float, float] = (0.0, 0.0, 1.0),
) -> np.ndarray:
    """World-from-camera [4, 4] of a camera at ``position`` whose optical axis points at
    ``look_at``, with image "up" (-y) along ``up`` as far as possible."""
    z = np.subtract(look_at, position, dtype=np.float64)
    if not np.any(z):
        raise ValueError("camera position and look_at coincide")
    z /= np.linalg.norm(z)
    x = np.cross(z, np.asarray(up, dtype=np.float64))
    if np.linalg.norm(x) < 1e-9:
        raise ValueError("camera up vector is parallel to the view direction")
    x /= np.linalg.norm(x)
    y = np.cross(z, x)
    pose = np.eye(4)
    pose[:3, :3] = np.stack([x, y, z], axis=1)
    pose[:3, 3] = position
    return pose


@dataclass(frozen=True)
class DepthCamera:
    """Intrinsics (pixels) and image size of a pinhole camera without lens distortion."""

    fx: float
    fy: float
    cx: float
    cy: float
    width: int
    height: int

    @classmethod
    def from_fov(cls, width: int, height: int, fov_y_deg: float) -> DepthCamera:
        """Square pixels, principal point at the image centre, vertical field of view."""
        if width < 1 or height < 1:
            raise ValueError(f"camera width/height must be >= 1, got {width}x{height}")
        if not 0.0 < fov_y_deg < 180.0:
            raise ValueError(f"fov_y_deg must be in (0, 180), got {fov_y_deg}")
        f = float(0.5 * height / np.tan(0.5 * np.deg2rad(fov_y_deg)))
        return cls(f, f, 0.5 * (width - 1), 0.5 * (height - 1), int(width), int(height))

    @classmethod
    def from_matrix(cls, K: np.ndarray, width: int, height: int) -> DepthCamera:
        K = np.asarray(K, dtype=np.float64)
        if K.shape != (3, 3):
            raise ValueError(f"intrinsics must be a [3, 3] matrix, got shape {K.shape}")
        if K[0, 0] <= 0 or K[1, 1] <= 0:
            raise ValueError(f"intrinsics: fx and fy must be > 0, got {K[0, 0]}, {K[1, 1]}")
        return cls(float(K[0, 0]), float(K[1, 1]), float(K[0, 2]), float(K[1, 2]), width, height)

    @property
    def matrix(self) -> np.ndarray:
        return np.array([[self.fx, 0.0, self.cx], [0.0, self.fy, self.cy], [0.0, 0.0, 1.0]])

    def pixel_rays(self) -> np.ndarray:
        """Camera-frame ray of every pixel, scaled to unit depth (z = 1): [H, W, 3]."""
        u, v = np.meshgrid(np.arange(self.width), np.arange(self.height))
        return np.stack(
            [(u - self.cx) / self.fx, (v - self.cy) / self.fy, np.ones(u.shape)], axis=-1
        )

    def unproject(self, depth: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """Camera-frame points of the valid pixels of ``depth`` [H, W] (metres; 0 or NaN =
        missing): (points [M, 3], flat pixel indices [M])."""
        depth = np.asarray(depth, dtype=np.float64)
        if depth.shape != (self.height, self.width):
            raise ValueError(
                f"depth frame is {depth.shape}, the camera is {self.height}x{self.width}"
            )
        flat = depth.reshape(-1)
        idx = np.flatnonzero(np.isfinite(flat) & (flat > 0))
        return self.pixel_rays().reshape(-1, 3)[idx] * flat[idx, None], idx
