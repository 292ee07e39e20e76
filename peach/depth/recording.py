"""RGB-D recordings on disk: what ``peach-observe`` reads.

Two layouts (docs/real_world.md):

- one ``.npz`` with ``depth`` [K, H, W] (integers in units of ``depth_scale`` metres, or
  floats in metres; 0 or NaN = no depth), ``rgb`` [K, H, W, 3] uint8, ``intrinsics``
  [3, 3], and optionally ``depth_scale`` (default 0.001), ``frames`` [K] (the simulation
  frame each image shows; default 0, 2, 4, ...: the built-in scenes observe every second
  frame), ``extrinsics`` [4, 4] (the camera's pose in the scene frame; else it is estimated
  from the ArUco board) and ``ball_diameter`` (metres);
- a folder with ``camera.yaml`` (``fx``, ``fy``, ``cx``, ``cy`` and the same optional keys)
  and the frames as ``depth/*.png`` (16-bit) and ``rgb/*.png``, paired in name order.
"""

from __future__ import annotations

from dataclasses import dataclass
from pathlib import Path

import numpy as np

from peach.depth.camera import DepthCamera
from peach.errors import DataError
from peach.io import atomic_write

OBSERVE_EVERY = 2  # the built-in scenes observe every second simulation frame


@dataclass
class Recording:
    depth: np.ndarray  # [K, H, W], metres (NaN = no depth)
    rgb: np.ndarray  # [K, H, W, 3] uint8
    camera: DepthCamera
    frames: np.ndarray  # [K] int
    extrinsics: np.ndarray | None = None  # [4, 4] world-from-camera
    ball_diameter: float | None = None
    source: str = "recording"

    def __len__(self) -> int:
        return len(self.depth)


def _metres(depth: np.ndarray, scale: float | None, source: str) -> np.ndarray:
    depth = np.asarray(depth)
    if np.issubdtype(depth.dtype, np.integer):
        out = depth.astype(np.float64) * (0.001 if scale is None else scale)
        out[depth == 0] = np.nan
    elif np.issubdtype(depth.dtype, np.floating):
        if scale is not None and scale != 1.0:
            raise DataError(
                f"{source}: float depth is read in metres, but depth_scale = {scale} was given "
                "(store integer depth with depth_scale, or float depth in metres)"
            )
        out = depth.astype(np.float64)
        out[~(out > 0)] = np.nan
    else:
        raise DataError(f"{source}: depth must be integers or floats, got dtype {depth.dtype}")
    return out


def from_arrays(fields: dict, source: str = "recording") -> Recording:
    """A checked recording from its fields (the ``.npz`` layout of the module doc)."""
    for key in ("depth", "rgb", "intrinsics"):
        if key not in fields:
            raise DataError(f"{source}: missing field {key!r} (expected depth, rgb, intrinsics)")
    scale = None if fields.get("depth_scale") is None else float(fields["depth_scale"])
    if scale is not None and not scale > 0:
        raise DataError(f"{source}: depth_scale must be > 0 metres per unit, got {scale}")
    depth = _metres(fields["depth"], scale, source)
    if depth.ndim != 3:
        raise DataError(f"{source}: depth must be [K, H, W], got shape {depth.shape}")
    K, H, W = depth.shape
    if K == 0:
        raise DataError(f"{source}: the recording has no frames")
    rgb = np.asarray(fields["rgb"])
    if rgb.shape != (K, H, W, 3) or rgb.dtype != np.uint8:
        raise DataError(
            f"{source}: rgb must be uint8 [{K}, {H}, {W}, 3] like depth, got {rgb.dtype} "
            f"{list(rgb.shape)}"
        )
    empty = [k for k in range(K) if not np.isfinite(depth[k]).any()]
    if empty:
        raise DataError(f"{source}: depth frame(s) {empty} have no valid pixel (all 0 or NaN)")
    try:
        camera = DepthCamera.from_matrix(np.asarray(fields["intrinsics"]), W, H)
    except ValueError as exc:
        raise DataError(f"{source}: {exc}") from exc
    frames = np.asarray(fields.get("frames", OBSERVE_EVERY * np.arange(K)), dtype=np.int64)
    if frames.shape != (K,) or (np.diff(frames) <= 0).any() or (frames < 0).any():
        raise DataError(f"{source}: frames must be {K} increasing indices >= 0, got {frames}")
    ext = fields.get("extrinsics")
    if ext is not None:
        ext = np.asarray(ext, dtype=np.float64)
        if ext.shape != (4, 4) or not np.allclose(ext[3], [0, 0, 0, 1]):
            raise DataError(f"{source}: extrinsics must be a [4, 4] rigid transform")
        if not np.allclose(ext[:3, :3].T @ ext[:3, :3], np.eye(3), atol=1e-5):
            raise DataError(f"{source}: extrinsics' rotation part is not orthonormal")
    ball = fields.get("ball_diameter")
    ball = None if ball is None else float(np.asarray(ball))
    if ball is not None and not ball > 0:
        raise DataError(f"{source}: ball_diameter must be > 0 metres, got {ball}")
    return Recording(depth, rgb, camera, frames, ext, ball, source)


def read_recording(path: str | Path) -> Recording:
    """A recording from an ``.npz`` file or a folder of PNG frames (see the module doc)."""
    path = Path(path)
    if not path.exists():
        raise DataError(f"recording={path}: no such file or folder")
    if path.is_dir():
        return _read_folder(path)
    try:
        z = np.load(path, allow_pickle=False)
    except (OSError, ValueError) as exc:
        raise DataError(f"recording={path}: not a readable .npz file ({exc})") from exc
    if not isinstance(z, np.lib.npyio.NpzFile):
        raise DataError(f"recording={path}: a single array, expected an .npz of named fields")
    with z:
        fields = {k: z[k] for k in z.files}
    return from_arrays(fields, f"recording={path}")


def _read_folder(path: Path) -> Recording:
    import yaml
    from PIL import Image

    meta_path = path / "camera.yaml"
    if not meta_path.exists():
        raise DataError(f"recording={path}: missing camera.yaml (fx, fy, cx, cy)")
    try:
        meta = yaml.safe_load(meta_path.read_text()) or {}
    except yaml.YAMLError as exc:
        raise DataError(f"{meta_path}: not valid YAML ({exc})") from None
    if not isinstance(meta, dict):
        raise DataError(f"{meta_path}: expected a mapping of fx, fy, cx, cy, ...")
    missing = [k for k in ("fx", "fy", "cx", "cy") if k not in meta]
    if missing:
        raise DataError(f"{meta_path}: missing intrinsics {missing}")
    depth_files = sorted((path / "depth").glob("*.png"))
    rgb_files = sorted((path / "rgb").glob("*.png"))
    if not depth_files or len(depth_files) != len(rgb_files):
        raise DataError(
            f"recording={path}: expected as many depth/*.png as rgb/*.png frames (>= 1), got "
            f"{len(depth_files)} and {len(rgb_files)}"
        )
    fields = {k: meta.get(k) for k in ("depth_scale", "frames", "extrinsics", "ball_diameter")}
    fields = {k: v for k, v in fields.items() if v is not None}
    fields["intrinsics"] = [[meta["fx"], 0, meta["cx"]], [0, meta["fy"], meta["cy"]], [0, 0, 1]]
    depth = [np.asarray(Image.open(f)) for f in depth_files]
    rgb = [np.asarray(Image.open(f).convert("RGB")) for f in rgb_files]
    for f, d, c in zip(depth_files, depth, rgb, strict=True):
        if d.shape != depth[0].shape or c.shape[:2] != d.shape:
            raise DataError(
                f"{f}: {d.shape} depth with {c.shape[:2]} colour; every frame must match "
                f"the first depth frame's {depth[0].shape}"
            )
    fields["depth"], fields["rgb"] = np.stack(depth), np.stack(rgb)
    return from_arrays(fields, f"recording={path}")


def write_recording(
    path: str | Path,
    depth: np.ndarray,
    rgb: np.ndarray,
    intrinsics: np.ndarray,
    depth_scale: float = 0.001,
    **optional,
) -> Path:
    """An ``.npz`` recording (atomic); ``optional``: frames, extrinsics, ball_diameter."""
    fields = {"depth": depth, "rgb": rgb, "intrinsics": intrinsics}
    if np.issubdtype(np.asarray(depth).dtype, np.integer):  # float depth is in metres
        fields["depth_scale"] = depth_scale
    fields.update({k: v for k, v in optional.items() if v is not None})
    return atomic_write(path, lambda tmp: np.savez_compressed(tmp, **fields))
