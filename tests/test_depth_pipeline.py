"""The depth pipeline (peach.depth, peach-observe) on rendered RGB-D frames: an analytic
plane and sphere, the Trampoline rig's ArUco board, the command end to end, and bad input."""

from __future__ import annotations

import sys
from dataclasses import replace

import numpy as np
import pytest
import trimesh

from peach.cli import observe
from peach.depth import DepthCamera, PipelineConfig, look_at_pose, process_frame
from peach.depth.ball import colour_labels, fit_sphere_centre
from peach.depth.outliers import radius_inliers
from peach.depth.recording import from_arrays, read_recording, write_recording
from peach.depth.render import DepthNoise, render_rgbd
from peach.depth.voxel import voxel_downsample
from peach.errors import ConfigError, DataError

CENTRE = np.array([0.02, 0.01, 0.05])
RADIUS = 0.03
CAMERA = DepthCamera.from_fov(320, 240, 60.0)
POSE = look_at_pose((0.0, -0.3, 0.35), (0.0, 0.0, 0.0))
CFG = PipelineConfig(
    crop_min=(-0.12, -0.12, -0.05),
    crop_max=(0.12, 0.12, 0.2),
    ball_diameter=2 * RADIUS,
    n_intermediate=1024,
    n_points=512,
)


def _plane_and_ball(noise: DepthNoise, seed: int = 0):
    """A green square plane (z = 0, 0.3 m) and a red ball above it, seen obliquely."""
    plane_v = np.array([[-0.15, -0.15, 0], [0.15, -0.15, 0], [0.15, 0.15, 0], [-0.15, 0.15, 0]])
    ball = trimesh.creation.icosphere(subdivisions=3, radius=RADIUS)
    v = np.concatenate([plane_v, ball.vertices + CENTRE])
    f = np.concatenate([[[0, 1, 2], [0, 2, 3]], ball.faces + 4])
    body = np.r_[0, 0, np.ones(len(ball.faces), int)]
    colours = np.array([[0.15, 0.5, 0.2], [0.8, 0.1, 0.1]])
    frame = render_rgbd(
        v, f, body, lambda p, face: colours[body[face]], CAMERA, POSE, noise,
        np.random.default_rng(seed),
    )  # fmt: skip
    depth = frame.depth * noise.depth_scale
    return np.where(frame.depth > 0, depth, np.nan), frame.rgb


def _errors(pts, types):
    plane = np.abs(pts[types == 0, 2])
    ball = np.abs(np.linalg.norm(pts[types == 1] - CENTRE, axis=1) - RADIUS)
    return plane.mean(), ball.mean()


def test_clean_frame_recovers_the_plane_and_the_sphere():
    depth, rgb = _plane_and_ball(DepthNoise.none())
    pts, types, info = process_frame(depth, rgb, CAMERA, POSE, CFG)
    assert pts.shape == (512, 3) and types.shape == (512,)
    plane, ball = _errors(pts, types)
    assert plane < 1e-3 and ball < 1e-3  # 1 mm depth quantisation
    assert np.linalg.norm(np.asarray(info["ball_centre"]) - CENTRE) < 1e-3
    # every point sits on the body it is labelled as
    on_ball = np.abs(np.linalg.norm(pts - CENTRE, axis=1) - RADIUS) < 3e-3
    assert ((types == 1) == on_ball).mean() > 0.98 and (types == 1).sum() > 10


def test_stereo_noise_stays_within_a_few_millimetres():
    depth, rgb = _plane_and_ball(DepthNoise())
    pts, types, info = process_frame(depth, rgb, CAMERA, POSE, CFG)
    plane, ball = _errors(pts, types)
    assert plane < 3e-3 and ball < 3e-3
    assert np.linalg.norm(np.asarray(info["ball_centre"]) - CENTRE) < 3e-3
    c = info["counts"]
    assert c["pixels"] > c["cropped"] > c["voxels"] >= c["inliers"] >= c["kept"]


def test_voxels_average_their_points_and_isolated_points_are_outliers():
    pts = np.array([[0.001, 0.001, 0.0], [0.003, 0.003, 0.0], [0.011, 0.0, 0.0]])
    grid, feat = voxel_downsample(pts, 0.005, np.array([[1.0], [3.0], [5.0]]))
    np.testing.assert_allclose(grid, [[0.002, 0.002, 0.0], [0.011, 0.0, 0.0]])
    np.testing.assert_allclose(feat, [[2.0], [5.0]])
    g = np.stack(np.meshgrid(np.arange(10), np.arange(10)), -1).reshape(-1, 2) * 0.005
    cloud = np.concatenate([np.c_[g, np.zeros(100)], [[0.3, 0.3, 0.3]]])
    keep = radius_inliers(cloud, 0.015, 20)
    assert not keep[-1] and keep[44]  # far point dropped, an interior one kept


def test_colour_smoothing_relabels_stray_points():
    rng = np.random.default_rng(0)
    ball = rng.normal(0, 0.005, (60, 3))
    sheet = rng.uniform(-0.05, 0.05, (200, 3)) * [1, 1, 0] + [0, 0, -0.03]
    pts = np.concatenate([ball, sheet])
    rgb = np.concatenate([np.tile([0.8, 0.1, 0.1], (60, 1)), np.tile([0.1, 0.5, 0.2], (200, 1))])
    rgb[:3] = [0.4, 0.4, 0.4]  # grey speckle on the ball
    rgb[100:103] = [0.8, 0.1, 0.1]  # red speckle on the sheet
    label = colour_labels(pts, rgb)
    np.testing.assert_array_equal(label, np.r_[np.ones(60, bool), np.zeros(200, bool)])
    # a camera sees the near cap only: the fit must find the centre behind it
    eye = np.array([0.0, -0.3, 0.35])
    v = trimesh.creation.icosphere(3).vertices
    cap = CENTRE + RADIUS * v[v @ (eye - CENTRE) / np.linalg.norm(eye - CENTRE) > 0.5]
    centre, rms = fit_sphere_centre(cap, RADIUS, viewpoint=eye)
    assert np.linalg.norm(centre - CENTRE) < 1e-6 and rms < 1e-6


@pytest.fixture(scope="module")
def trampoline_recording(tmp_path_factory):
    """Two observed frames of a tiny Trampoline trajectory rendered by the scene's rig."""
    from peach_plugins.scenes.trampoline import Trampoline
    from peach_plugins.scenes.trampoline.rgbd import Rig, render_record

    scene = Trampoline()
    preset = scene.presets["tiny"]
    rng = np.random.default_rng(3)
    params = scene.sample_params(rng, "test", preset)
    rec = scene.generate_trajectory(params, rng, preset)
    rec = dict(rec, pc_frames=rec["pc_frames"][:2])
    rig = Rig()
    fields, _ = render_record(rec, rig, rng)
    path = tmp_path_factory.mktemp("rgbd") / "rec.npz"
    write_recording(path, **fields, ball_diameter=float(params[4]))
    return path, fields, rig, rec


def test_board_gives_the_camera_pose(trampoline_recording):
    pytest.importorskip("cv2")  # the extra peach[real]
    from peach.depth.markers import MarkerBoard, estimate_pose

    _, fields, rig, _ = trampoline_recording
    pose, info = estimate_pose(fields["rgb"][0], rig.camera, MarkerBoard())
    assert info["markers"] == [0, 1, 2, 3] and info["inliers"] == 16
    cos = (np.trace(pose[:3, :3].T @ rig.pose[:3, :3]) - 1) / 2
    assert np.degrees(np.arccos(min(cos, 1.0))) < 0.2
    assert np.linalg.norm(pose[:3, 3] - rig.pose[:3, 3]) < 2e-3


def test_observe_writes_a_context_simulate_reads(trampoline_recording, tmp_path, capsys):
    pytest.importorskip("cv2")
    from peach.cli.simulate import read_contexts

    path, fields, _, rec = trampoline_recording
    out = tmp_path / "ctx.npz"
    assert observe.main([f"recording={path}", f"out={out}", "progress=false"]) == 0
    assert '"source": "aruco"' in capsys.readouterr().out
    (ctx,), _ = read_contexts(out, 0, None)
    assert ctx["pc_pos"].shape == (2, 1024, 3) and ctx["pc_type"].shape == (2, 1024)
    np.testing.assert_array_equal(ctx["pc_frames"], rec["pc_frames"])
    assert (ctx["pc_type"] == 1).any(axis=1).all()  # the ball is found in every frame
    # the recovered sheet lies on the true sheet (tiny mesh, stereo noise: a few mm)
    from peach.sensing.point_to_mesh import object_surface, point_to_surface

    surface = object_surface(rec["cells"], rec["node_type"], 3)
    for k, t in enumerate(rec["pc_frames"]):
        sheet = ctx["pc_pos"][k][ctx["pc_type"][k] == 0]
        assert point_to_surface(sheet, rec["mesh_pos"][t], surface).mean() < 5e-3


def test_folder_of_pngs_reads_as_the_npz(trampoline_recording, tmp_path):
    import yaml
    from PIL import Image

    path, fields, rig, _ = trampoline_recording
    (tmp_path / "depth").mkdir()
    (tmp_path / "rgb").mkdir()
    for k in range(len(fields["depth"])):
        Image.fromarray(fields["depth"][k]).save(tmp_path / "depth" / f"{k:04d}.png")
        Image.fromarray(fields["rgb"][k]).save(tmp_path / "rgb" / f"{k:04d}.png")
    c = rig.camera
    meta = {"fx": c.fx, "fy": c.fy, "cx": c.cx, "cy": c.cy, "frames": [0, 2]}
    (tmp_path / "camera.yaml").write_text(yaml.safe_dump(meta))
    a, b = read_recording(path), read_recording(tmp_path)
    np.testing.assert_array_equal(a.frames, b.frames)
    np.testing.assert_array_equal(a.depth, b.depth)
    np.testing.assert_array_equal(a.rgb, b.rgb)
    assert a.camera == b.camera


def _fields(**change):
    depth = np.full((2, 4, 5), 500, np.uint16)
    fields = {"depth": depth, "rgb": np.zeros((2, 4, 5, 3), np.uint8), "intrinsics": np.eye(3)}
    fields.update(change)
    return {k: v for k, v in fields.items() if v is not None}


@pytest.mark.parametrize(
    ("change", "message"),
    [
        ({"intrinsics": None}, "missing field 'intrinsics'"),
        ({"depth": np.zeros((2, 4, 5), np.uint16)}, r"frame\(s\) \[0, 1\] have no valid pixel"),
        ({"depth": np.full((2, 4, 5), np.nan)}, "no valid pixel"),
        ({"rgb": np.zeros((2, 4, 4, 3), np.uint8)}, r"rgb must be uint8 \[2, 4, 5, 3\]"),
        ({"intrinsics": np.zeros((3, 3))}, "fx and fy must be > 0"),
        ({"frames": np.array([2, 1])}, "frames must be 2 increasing"),
        ({"extrinsics": np.ones((4, 4))}, "extrinsics must be a"),
    ],
)
def test_bad_recordings_are_refused_by_name(tmp_path, change, message):
    path = tmp_path / "bad.npz"
    np.savez(path, **_fields(**change))
    with pytest.raises(DataError, match=message) as err:
        read_recording(path)
    assert "bad.npz" in str(err.value)


def test_other_recording_mistakes_are_named(tmp_path):
    np.save(tmp_path / "one.npy", np.zeros(3))
    (tmp_path / "one.npy").rename(tmp_path / "one.npz")
    with pytest.raises(DataError, match="one.npz: a single array"):
        read_recording(tmp_path / "one.npz")
    depth = np.full((2, 4, 5), 0.5, np.float32)  # metres, but a scale given as for mm units
    np.savez(tmp_path / "f.npz", **_fields(depth=depth), depth_scale=0.001)
    with pytest.raises(DataError, match="float depth is read in metres"):
        read_recording(tmp_path / "f.npz")
    (tmp_path / "cam").mkdir()
    (tmp_path / "cam" / "camera.yaml").write_text("- just\n- a list\n")
    with pytest.raises(DataError, match="camera.yaml: expected a mapping"):
        read_recording(tmp_path / "cam")


def test_a_cloud_above_the_sheet_is_refused_not_emptied():
    """Everything above max_object_height and no ball (a board plane far from the sheet's)."""
    depth, rgb = _plane_and_ball(DepthNoise.none())
    lifted = POSE.copy()
    lifted[2, 3] += 0.05  # the scene frame 5 cm too low: the plane seems 5 cm up
    with pytest.raises(DataError, match="no point left at or below max_object_height"):
        process_frame(depth, rgb, CAMERA, lifted, replace(CFG, ball_diameter=None))


def test_missing_camera_yaml_and_unseen_board_are_named(tmp_path, monkeypatch):
    pytest.importorskip("cv2")
    with pytest.raises(DataError, match="missing camera.yaml"):
        read_recording(tmp_path)
    from peach.depth.pipeline import process_recording

    rec = from_arrays(_fields(), "dark.npz")
    with pytest.raises(DataError, match="dark.npz, frame 0: found 0 of the board's markers"):
        process_recording(rec, PipelineConfig())
    pytest.importorskip("cv2")
    monkeypatch.setitem(sys.modules, "cv2", None)  # OpenCV not installed
    with pytest.raises(DataError, match=r"peach\[real\]"):
        process_recording(rec, PipelineConfig())
    rec = replace(rec, extrinsics=np.eye(4))  # given extrinsics need no OpenCV
    with pytest.raises(DataError, match="no depth point inside the crop box"):
        process_recording(rec, PipelineConfig())


def test_observe_options_are_checked(tmp_path):
    with pytest.raises(ConfigError, match="expected a .npz"):
        observe.parse_args(["recording=r.npz", "out=ctx.h5"])
    with pytest.raises(ConfigError, match="ball_diameter=-1"):
        observe.parse_args(["recording=r.npz", "out=c.npz", "ball_diameter=-1"])
    np.savez(tmp_path / "r.npz", **_fields())
    args = [f"recording={tmp_path / 'r.npz'}", f"out={tmp_path / 'c.npz'}", "extrinsics=given"]
    assert observe.main(args) == 2
    args = [f"recording={tmp_path / 'r.npz'}", f"out={tmp_path / 'c.npz'}"]  # no ball size
    with pytest.raises(ConfigError, match="pass ball_diameter=<metres>, or ball_diameter=none"):
        observe.run(observe.parse_args(args))
    assert not (tmp_path / "c.npz").exists()


def test_recorded_depth_drives_a_trained_model(tmp_path):
    """The whole real-world path on a tiny Trampoline model: a rendered RGB-D recording of
    a test trajectory -> peach-observe -> peach-simulate with that context."""
    pytest.importorskip("cv2")
    import json

    from conftest import run_cli

    from peach.data.dataset import TaskStore
    from peach_plugins.scenes.trampoline.rgbd import Rig, render_record

    data = tmp_path / "data"
    run_cli("peach-data", "scene=trampoline", "preset=tiny", f"data_dir={data}", "progress=false")
    run = tmp_path / "run"
    run_cli(
        "peach-train", "scene=trampoline", "preset=tiny", f"data_dir={data}", "logger=csv",
        "trainer.progress=false", f"hydra.run.dir={run}",
    )  # fmt: skip
    test = data / "trampoline" / "tiny" / "test.h5"
    store = TaskStore(test)
    fields, _ = render_record(store.traj(0, 0), Rig(), np.random.default_rng(0))
    write_recording(tmp_path / "rec.npz", **fields, ball_diameter=float(store.params(0)[4]))
    n = store.traj(0, 0)["pc_pos"].shape[1]  # the model's cloud size
    ctx = tmp_path / "ctx"
    assert observe.main([f"recording={tmp_path / 'rec.npz'}", f"out={ctx / 'rec0.npz'}",
                         f"n_points={n}", "progress=false"]) == 0  # fmt: skip
    p = run_cli(
        "peach-simulate", f"checkpoint={run / 'checkpoints' / 'best.ckpt'}", f"context={ctx}",
        f"mesh={test}", "mesh_traj=1", "format=vtu", f"out={tmp_path / 'sim'}", "progress=false",
    )  # fmt: skip
    summary = json.loads(p.stdout)
    assert np.isfinite(summary["rollout_mse_world"])
    from peach.sensing.point_to_mesh import object_surface, point_to_surface

    rec, got = store.traj(0, 0), np.load(ctx / "rec0.npz")
    np.testing.assert_array_equal(got["pc_frames"], rec["pc_frames"])
    surface = object_surface(rec["cells"], rec["node_type"], 3)
    for k, t in enumerate(rec["pc_frames"]):  # the context is the trajectory's sheet
        sheet = got["pc_pos"][k][got["pc_type"][k] == 0]
        assert point_to_surface(sheet, rec["mesh_pos"][t], surface).mean() < 5e-3
    pred = np.load(tmp_path / "sim" / "predictions.npz")["task0_traj1_pred"]
    assert pred.shape == store.traj(0, 1)["mesh_pos"].shape and np.isfinite(pred).all()
