"""Depth frames -> the context clouds a model reads (the paper's real-world preprocessing).

Per frame: unproject the valid pixels, move them into the scene frame (the camera's pose),
crop, voxel-downsample, drop points with few neighbours, FPS, label the ball by colour, fit a
sphere of the known diameter, keep the ball's points inside it (type 1) and drop the other
points above the sheet (a robot arm, say), FPS to the model's cloud size.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from peach.depth.ball import colour_labels, fit_sphere_centre
from peach.depth.camera import DepthCamera
from peach.depth.outliers import radius_inliers
from peach.depth.recording import Recording
from peach.depth.voxel import voxel_downsample
from peach.errors import DataError
from peach.sensing.fps import farthest_point_sample


@dataclass(frozen=True)
class PipelineConfig:
    """The steps' settings; the defaults are the paper's, the crop box the Trampoline's
    (sheet 260 mm square, centred at the origin, at rest on z = 0)."""

    crop_min: tuple[float, float, float] = (-0.129, -0.129, -0.15)
    crop_max: tuple[float, float, float] = (0.129, 0.129, 0.35)
    voxel: float = 0.005
    outlier_radius: float = 0.015
    outlier_neighbours: int = 20
    n_intermediate: int = 2048
    n_points: int = 1024
    ball_diameter: float | None = None  # None: no ball, every point is the object's
    ball_hue: tuple[float, float] = (-20.0, 20.0)  # degrees: red
    ball_min_points: int = 10
    ball_tolerance: float = 0.004  # m beyond the radius that still counts as the ball
    max_object_height: float | None = 0.01  # m: higher points outside the ball are dropped

    def __post_init__(self) -> None:
        for name in ("voxel", "outlier_radius"):
            if not getattr(self, name) > 0:
                raise ValueError(f"{name} must be > 0, got {getattr(self, name)}")
        if not 0 < self.n_points <= self.n_intermediate:
            raise ValueError(
                f"need 0 < n_points <= n_intermediate, got {self.n_points}, {self.n_intermediate}"
            )
        if self.ball_min_points < 4:
            raise ValueError(
                f"ball_min_points must be >= 4 (a sphere fit), got {self.ball_min_points}"
            )
        if self.ball_diameter is not None and not self.ball_diameter > 0:
            raise ValueError(f"ball_diameter must be > 0 metres, got {self.ball_diameter}")
        if not np.all(np.less(self.crop_min, self.crop_max)):
            raise ValueError(f"crop_min {self.crop_min} must lie below crop_max {self.crop_max}")


def process_frame(
    depth: np.ndarray,
    rgb: np.ndarray,
    camera: DepthCamera,
    pose: np.ndarray,
    cfg: PipelineConfig,
    source: str = "frame",
) -> tuple[np.ndarray, np.ndarray, dict]:
    """One depth frame [H, W] (metres, NaN = none) and its colours [H, W, 3] uint8 -> the
    cloud [n_points, 3] float32 in the scene frame, its types [n_points] int8 (0 object,
    1 ball) and the point count after each step."""
    pts, pix = camera.unproject(depth)
    if len(pts) == 0:
        raise DataError(f"{source}: the depth frame has no valid pixel")
    pts = pts @ pose[:3, :3].T + pose[:3, 3]
    col = rgb.reshape(-1, 3)[pix] / 255.0
    counts = {"pixels": len(pts)}
    keep = np.all((pts >= cfg.crop_min) & (pts <= cfg.crop_max), axis=1)
    pts, col = pts[keep], col[keep]
    counts["cropped"] = len(pts)
    if len(pts) == 0:
        raise DataError(
            f"{source}: no depth point inside the crop box {cfg.crop_min}..{cfg.crop_max} m "
            "(wrong extrinsics or depth_scale?)"
        )
    pts, col = voxel_downsample(pts, cfg.voxel, col)
    counts["voxels"] = len(pts)
    keep = radius_inliers(pts, cfg.outlier_radius, cfg.outlier_neighbours)
    pts, col = pts[keep], col[keep]
    counts["inliers"] = len(pts)
    if len(pts) == 0:
        raise DataError(
            f"{source}: every point has fewer than {cfg.outlier_neighbours} neighbours within "
            f"{cfg.outlier_radius} m"
        )
    pick = farthest_point_sample(pts, min(cfg.n_intermediate, len(pts)))
    pts, col = pts[pick], col[pick]
    types = np.zeros(len(pts), np.int8)
    info = {"counts": counts, "ball_centre": None, "ball_rms": None}
    inside = np.zeros(len(pts), bool)
    if cfg.ball_diameter is not None:
        ball = colour_labels(pts, col, cfg.ball_hue)
        if ball.sum() >= cfg.ball_min_points:
            r = 0.5 * cfg.ball_diameter
            centre, rms = fit_sphere_centre(pts[ball], r, viewpoint=pose[:3, 3])
            inside = np.linalg.norm(pts - centre, axis=1) <= r + cfg.ball_tolerance
            types[inside] = 1
            info["ball_centre"], info["ball_rms"] = centre.tolist(), rms
    if cfg.max_object_height is not None:  # what is above the sheet and not the ball: an arm
        keep = inside | (pts[:, 2] <= cfg.max_object_height)
        pts, types = pts[keep], types[keep]
    if len(pts) == 0:
        raise DataError(
            f"{source}: no point left at or below max_object_height = {cfg.max_object_height} m "
            "outside the ball (is the board's plane the sheet's rest plane?)"
        )
    counts["kept"] = len(pts)
    pick = farthest_point_sample(pts, cfg.n_points)  # repeats points when fewer
    return pts[pick].astype(np.float32), types[pick], info


def process_recording(
    rec: Recording, cfg: PipelineConfig, board=None, progress: bool = False
) -> tuple[dict[str, np.ndarray], dict]:
    """Every frame of ``rec`` -> a context: {"pc_pos" [K, P, 3], "pc_type" [K, P],
    "pc_frames" [K]} (what ``peach-simulate context=`` reads), and a summary (the
    extrinsics used and where they came from, per-frame counts and ball fits)."""
    if rec.extrinsics is not None:
        pose, calib = rec.extrinsics, {"source": "given"}
    else:
        from peach.depth.markers import MarkerBoard

        pose, calib = _best_pose(rec, board or MarkerBoard())
    frames = range(len(rec))
    if progress:
        from tqdm import tqdm

        frames = tqdm(frames, desc="frames", unit="frame")
    pos, typ, infos = [], [], []
    for k in frames:
        p, t, info = process_frame(
            rec.depth[k], rec.rgb[k], rec.camera, pose, cfg, f"{rec.source}, frame {k}"
        )
        pos.append(p)
        typ.append(t)
        infos.append(info)
    context = {
        "pc_pos": np.stack(pos),
        "pc_type": np.stack(typ),
        "pc_frames": rec.frames.astype(np.int32),
    }
    return context, {"extrinsics": pose.tolist(), "calibration": calib, "frames": infos}


def _best_pose(rec: Recording, board, tries: int = 3) -> tuple[np.ndarray, dict]:
    """The board pose from the frame, of the first ``tries``, that shows the most markers,
    with the smallest reprojection error among those (the camera is fixed over a
    recording)."""
    from peach.depth.markers import estimate_pose

    best, errors = None, []
    for k in range(min(tries, len(rec))):
        try:
            pose, info = estimate_pose(
                rec.rgb[k], rec.camera, board, source=f"{rec.source}, frame {k}"
            )
        except DataError as exc:
            errors.append(str(exc))
            continue
        # more markers first (fewer corners fit more easily), then the smaller error
        if best is None or (-len(info["markers"]), info["reproj_px"]) < (
            -len(best[1]["markers"]),
            best[1]["reproj_px"],
        ):
            best = (pose, {"source": "aruco", "frame": k, **info})
    if best is None:
        raise DataError("; ".join(errors))
    return best
