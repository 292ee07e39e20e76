"""The depth pipeline on rendered RGB-D recordings of simulated Trampoline trajectories,
measured against the true surfaces.

Each trajectory (the scene's full 25 x 25 sheet and 162-node ball at the ``small`` preset's
cloud sizes, parameters drawn as for the test split with balls of 40 mm and more, the sizes
of the paper's real balls) is simulated, its observed
frames are rendered by the Trampoline's RGB-D rig (``peach_plugins.scenes.trampoline.rgbd``)
and run through ``peach.depth.process_recording`` under three conditions:

- ``clean``: a perfect sensor (quantisation to 1 mm kept), the true extrinsics, no robot arm:
  what the pipeline's own steps (crop, voxels, outlier removal, FPS) cost;
- ``stereo, given extrinsics``: the stereo sensor and the robot arm below, with the true
  extrinsics (all but the calibration);
- ``stereo``: the stereo noise model (depth noise growing with z^2, grazing-angle and edge
  artefacts, holes), the extrinsics estimated from the ArUco board, the robot arm in view.

Per frame it measures the point-to-mesh distance of the recovered object points to the true
sheet and of the ball points to the true ball, the share of points labelled as the body they
lie nearest to, the fitted ball centre's error, the symmetric Chamfer distance to the
dataset's clean cloud of the same frame, and the extrinsics' error.

    python benchmarks/real_world_pipeline.py [--trajectories 4] [--seed 0] [--json FILE]
"""

from __future__ import annotations

import argparse
import json
import platform
import time
from dataclasses import replace
from datetime import date

import numpy as np
import torch
from scipy.spatial import cKDTree

from peach.depth.pipeline import PipelineConfig, process_recording
from peach.depth.recording import from_arrays
from peach.depth.render import DepthNoise
from peach.sensing import observe_3d
from peach.sensing.point_to_mesh import object_surface, point_to_surface
from peach_plugins.scenes.trampoline import CAMERAS, Trampoline
from peach_plugins.scenes.trampoline.rgbd import Rig, render_record


def _rotation_deg(a: np.ndarray, b: np.ndarray) -> float:
    c = (np.trace(a[:3, :3].T @ b[:3, :3]) - 1.0) / 2.0
    return float(np.degrees(np.arccos(np.clip(c, -1.0, 1.0))))


def frame_metrics(pts, types, rec, t, clean_cloud, centre) -> dict:
    """Errors (mm) of one recovered cloud against frame ``t`` of the true trajectory."""
    pos = np.asarray(rec["mesh_pos"][t], dtype=np.float64)
    node_type = np.asarray(rec["node_type"])
    cells = np.asarray(rec["cells"])
    sheet = object_surface(cells, node_type, 3)
    ball = cells[(node_type[cells] == 3).all(1)]
    pts = np.asarray(pts, np.float64)
    d_sheet = point_to_surface(pts, pos, sheet)
    d_ball = point_to_surface(pts, pos, ball)
    nearest_ball = d_ball < d_sheet
    out = {
        "p2m_object_mm": 1e3 * float(d_sheet[types == 0].mean()),
        "p2m_ball_mm": 1e3 * float(d_ball[types == 1].mean()) if (types == 1).any() else None,
        "label_accuracy": float(((types == 1) == nearest_ball).mean()),
        "ball_points": int((types == 1).sum()),
    }
    a, b = cKDTree(pts), cKDTree(clean_cloud)
    out["chamfer_mm"] = 1e3 * 0.5 * float(a.query(clean_cloud)[0].mean() + b.query(pts)[0].mean())
    true_centre = pos[node_type == 3].mean(0)
    out["ball_centre_mm"] = (
        1e3 * float(np.linalg.norm(np.asarray(centre) - true_centre)) if centre else None
    )
    return out


def run_condition(rec, rig: Rig, diameter: float, rng, given_pose: bool) -> dict:
    t0 = time.perf_counter()
    fields, _ = render_record(rec, rig, rng)
    if given_pose:
        fields["extrinsics"] = rig.pose
    t_render = time.perf_counter() - t0
    recording = from_arrays(fields, "rendered")
    t0 = time.perf_counter()
    ctx, info = process_recording(recording, PipelineConfig(ball_diameter=diameter))
    t_pipe = time.perf_counter() - t0
    pose = np.asarray(info["extrinsics"])
    frames = []
    for k, t in enumerate(recording.frames):
        clean = np.asarray(rec["pc_pos"][k], np.float64)
        m = frame_metrics(
            ctx["pc_pos"][k],
            ctx["pc_type"][k],
            rec,
            int(t),
            clean,
            info["frames"][k]["ball_centre"],
        )
        frames.append(m)
    return {
        "frames": frames,
        "rotation_error_deg": _rotation_deg(pose, rig.pose),
        "translation_error_mm": 1e3 * float(np.linalg.norm(pose[:3, 3] - rig.pose[:3, 3])),
        "calibration": info["calibration"],
        "render_s_per_frame": t_render / len(recording),
        "pipeline_s_per_frame": t_pipe / len(recording),
    }


def plane_steps(seeds: int = 5) -> dict:
    """Mean distance (mm) of a noisy plane's points to the plane after each step: per pixel,
    per voxel (after the outlier filter), after FPS to 1,024. The plane (z = 0, 0.3 m square)
    is seen from 0.46 m, obliquely, by a 320 x 240 stereo sensor."""
    import trimesh  # noqa: F401  (the renderer's ray engine)

    from peach.depth import DepthCamera, look_at_pose
    from peach.depth.outliers import radius_inliers
    from peach.depth.render import render_rgbd
    from peach.depth.voxel import voxel_downsample
    from peach.sensing.fps import farthest_point_sample

    cam = DepthCamera.from_fov(320, 240, 60.0)
    pose = look_at_pose((0.0, -0.3, 0.35), (0.0, 0.0, 0.0))
    v = np.array([[-0.15, -0.15, 0], [0.15, -0.15, 0], [0.15, 0.15, 0], [-0.15, 0.15, 0]])
    f = np.array([[0, 1, 2], [0, 2, 3]])
    out = {"pixels": [], "voxels": [], "fps": []}
    for seed in range(seeds):
        frame = render_rgbd(
            v, f, np.zeros(2, int), lambda p, i: np.full((len(p), 3), 0.5), cam, pose,
            DepthNoise(), np.random.default_rng(seed),
        )  # fmt: skip
        depth = np.where(frame.depth > 0, frame.depth * 1e-3, np.nan)
        pts = cam.unproject(depth)[0] @ pose[:3, :3].T + pose[:3, 3]
        pts = pts[np.all(np.abs(pts[:, :2]) <= 0.12, axis=1)]
        out["pixels"].append(np.abs(pts[:, 2]).mean())
        vox = voxel_downsample(pts, 0.005)[0]
        vox = vox[radius_inliers(vox, 0.015, 20)]
        out["voxels"].append(np.abs(vox[:, 2]).mean())
        out["fps"].append(np.abs(vox[farthest_point_sample(vox, 1024), 2]).mean())
    return {k: 1e3 * float(np.mean(x)) for k, x in out.items()}


def _mean(rows, key):
    vals = [r[key] for r in rows if r[key] is not None]
    return float(np.mean(vals)) if vals else None


def summarise(runs: list[dict]) -> dict:
    frames = [f for r in runs for f in r["frames"]]
    out = {k: _mean(frames, k) for k in frames[0]}
    out["frames_with_ball_fit"] = sum(f["ball_centre_mm"] is not None for f in frames)
    out["frames"] = len(frames)
    for k in (
        "rotation_error_deg",
        "translation_error_mm",
        "render_s_per_frame",
        "pipeline_s_per_frame",
    ):
        out[k] = _mean(runs, k)
    return out


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--trajectories", type=int, default=4)
    ap.add_argument("--seed", type=int, default=0)
    ap.add_argument("--json", default=None)
    args = ap.parse_args()
    torch.set_num_threads(1)
    scene = Trampoline()
    preset = replace(scene.presets["small"], options={"min_diameter": 0.04})
    rng = np.random.default_rng([args.seed, 0])  # parameters and simulations
    render_rng = np.random.default_rng([args.seed, 1])  # sensing: conditions can change alone
    diameter_index = scene.param_names.index("ball_diameter")
    conditions = {
        "clean": (Rig(noise=DepthNoise.none(), arm=False), True),
        "stereo, given extrinsics": (Rig(), True),
        "stereo": (Rig(), False),
    }
    runs = {c: [] for c in conditions}
    truth = []
    for i in range(args.trajectories):
        params = scene.sample_params(rng, "test", preset)
        rec = scene.generate_trajectory(params, rng, preset)
        # the dataset's own clean clouds against the true surfaces (~0), and against a
        # second observation of the same frames (another pixel jitter and FPS start): the
        # Chamfer distance two equally good 1,024-point clouds of one surface have
        cells, is_ball = rec["cells"], (rec["node_type"][rec["cells"]] == 3).all(1)
        bodies = [(cells[~is_ball], 0), (cells[is_ball], 1)]
        again = observe_3d(rec["mesh_pos"], bodies, CAMERAS, preset.n_points, rng=render_rng)[0]
        floor = []
        for k, t in enumerate(rec["pc_frames"]):
            m = frame_metrics(rec["pc_pos"][k], rec["pc_type"][k], rec, int(t), again[k], None)
            floor.append((m["p2m_object_mm"], m["chamfer_mm"]))
        truth.append(np.mean(floor, axis=0))
        for c, (rig, given) in conditions.items():
            r = run_condition(rec, rig, float(params[diameter_index]), render_rng, given)
            r["params"] = dict(zip(scene.param_names, map(float, params), strict=True))
            runs[c].append(r)
            s = summarise([r])
            print(
                f"trajectory {i} ({c}): object {s['p2m_object_mm']:.2f} mm, ball "
                f"{s['p2m_ball_mm']:.2f} mm, chamfer {s['chamfer_mm']:.2f} mm, labels "
                f"{s['label_accuracy']:.3f}, rotation {s['rotation_error_deg']:.3f} deg",
                flush=True,
            )
    result = {
        "date": date.today().isoformat(),
        "machine": f"{platform.machine()}, {platform.processor() or 'cpu'}, 1 thread",
        "command": "python benchmarks/real_world_pipeline.py "
        f"--trajectories {args.trajectories} --seed {args.seed}",
        "dataset_cloud": {
            "p2m_object_mm": float(np.mean(truth, axis=0)[0]),
            "chamfer_to_reobservation_mm": float(np.mean(truth, axis=0)[1]),
        },
        "summary": {c: summarise(rs) for c, rs in runs.items()},
        "plane_steps_mm": plane_steps(),
        "runs": runs,
    }
    text = json.dumps(result, indent=1)
    if args.json:
        from pathlib import Path

        from peach.io import atomic_write_text

        Path(args.json).parent.mkdir(parents=True, exist_ok=True)
        atomic_write_text(args.json, text)
    print(json.dumps(result["summary"], indent=1))


if __name__ == "__main__":
    main()
