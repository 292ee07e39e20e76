"""The Trampoline's RGB-D rig: a stereo depth camera above the sheet, as in the paper's lab
(a ZED Mini at 480 x 853), ArUco markers on the rigid frame around the sheet, a floor below
and, optionally, the robot arm that released the ball. Renders a trajectory's observed frames
as a recording for the depth pipeline (``peach.depth``), with the true body of each pixel.
"""

from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np

from peach.depth.camera import DepthCamera, look_at_pose
from peach.depth.markers import MarkerBoard
from peach.depth.render import DepthNoise, RGBDFrame, render_rgbd
from peach_plugins.scenes.trampoline import CAMERAS
from peach_plugins.scenes.trampoline.physics import SIZE

# bodies of the rendered scene, in this order (the index is ``RGBDFrame.body``)
BODIES = ("sheet", "ball", "frame", "markers", "floor", "arm")
ALBEDO = {
    "sheet": (0.15, 0.50, 0.20),  # green latex
    "ball": (0.80, 0.10, 0.10),  # red
    "frame": (0.70, 0.70, 0.70),
    "floor": (0.45, 0.35, 0.25),
    "arm": (0.55, 0.55, 0.60),
}
FRAME_OUTER = 0.22  # m, half-width of the rigid frame's outer edge
FLOOR_Z = -0.30  # m
ARM_WIDTH = 0.04  # m
ARM_GAP = 0.08  # m from the ball's top at frame 0 to the gripper


@dataclass(frozen=True)
class Rig:
    camera: DepthCamera = field(default_factory=lambda: DepthCamera.from_fov(848, 480, 60.0))
    pose: np.ndarray = field(  # where the scene's point-cloud camera sits
        default_factory=lambda: look_at_pose(CAMERAS[0].position, CAMERAS[0].look_at, CAMERAS[0].up)
    )
    board: MarkerBoard = field(default_factory=MarkerBoard)
    noise: DepthNoise = field(default_factory=DepthNoise)
    arm: bool = True


def _quad(c0: tuple, c1: tuple, z: float) -> tuple[np.ndarray, np.ndarray]:
    (x0, y0), (x1, y1) = c0, c1
    v = np.array([[x0, y0, z], [x1, y0, z], [x1, y1, z], [x0, y1, z]], dtype=np.float64)
    return v, np.array([[0, 1, 2], [0, 2, 3]])


def _box(lo: np.ndarray, hi: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    corners = np.array([[x, y, z] for x in (0, 1) for y in (0, 1) for z in (0, 1)], float)
    v = lo + corners * (hi - lo)
    f = [[0, 1, 3], [0, 3, 2], [4, 6, 7], [4, 7, 5], [0, 4, 5], [0, 5, 1]]
    f += [[2, 3, 7], [2, 7, 6], [0, 2, 6], [0, 6, 4], [1, 5, 7], [1, 7, 3]]
    return v, np.array(f)


def _static(rig: Rig) -> list[tuple[np.ndarray, np.ndarray, int]]:
    """(vertices, faces, body) of the frame ring, the marker tiles and the floor."""
    h, H = 0.5 * SIZE, FRAME_OUTER
    ring = [((-H, -H), (H, -h)), ((-H, h), (H, H)), ((-H, -h), (-h, h)), ((h, -h), (H, h))]
    parts = [(*_quad(a, b, -0.001), BODIES.index("frame")) for a, b in ring]
    parts.append((*rig.board.tiles(), BODIES.index("markers")))
    parts.append((*_quad((-0.8, -0.8), (0.8, 0.8), FLOOR_Z), BODIES.index("floor")))
    return parts


def render_frame(
    pos: np.ndarray,
    cells: np.ndarray,
    node_type: np.ndarray,
    rig: Rig,
    rng: np.random.Generator,
    arm_base: np.ndarray | None = None,
) -> RGBDFrame:
    """RGB-D image of one mesh frame ``pos`` [N, 3] (sheet nodes, then the ball's type-3
    nodes; ``cells`` [F, 3]); ``arm_base`` [3] is the bottom centre of the robot arm."""
    ball_cell = (np.asarray(node_type)[cells] == 3).all(1)
    parts = [
        (pos, cells[~ball_cell], BODIES.index("sheet")),
        (pos, cells[ball_cell], BODIES.index("ball")),
        *_static(rig),
    ]
    if arm_base is not None:
        w = 0.5 * ARM_WIDTH
        lo = np.asarray(arm_base) - [w, w, 0.0]
        parts.append((*_box(lo, lo + [ARM_WIDTH, ARM_WIDTH, 0.6]), BODIES.index("arm")))
    verts, faces, body, offset = [], [], [], 0
    for v, f, b in parts:
        verts.append(v)
        faces.append(np.asarray(f) + offset)
        body.append(np.full(len(f), b))
        offset += len(v)
    verts, faces, body = np.concatenate(verts), np.concatenate(faces), np.concatenate(body)
    markers = BODIES.index("markers")
    colour = np.array([ALBEDO.get(name, (1.0, 1.0, 1.0)) for name in BODIES])
    first_tile = int(np.flatnonzero(body == markers)[0])

    def albedo(points: np.ndarray, face: np.ndarray) -> np.ndarray:
        out = colour[body[face]]
        on = body[face] == markers
        if on.any():
            grey = rig.board.albedo(points[on], (face[on] - first_tile) // 2)
            out[on] = grey[:, None]
        return out

    return render_rgbd(verts, faces, body, albedo, rig.camera, rig.pose, rig.noise, rng)


def render_record(
    record: dict, rig: Rig, rng: np.random.Generator
) -> tuple[dict[str, np.ndarray], np.ndarray]:
    """The observed frames (``pc_frames``) of a Trampoline trajectory ``record`` as a
    recording's fields (``depth``, ``rgb``, ``intrinsics``, ``depth_scale``, ``frames``; no
    extrinsics: the board gives them) and the true body per pixel [K, H, W]."""
    pos = np.asarray(record["mesh_pos"], dtype=np.float64)
    node_type = np.asarray(record["node_type"])
    cells = np.asarray(record["cells"])
    ball = node_type == 3
    arm = None
    if rig.arm:
        top = pos[0, ball].max(0)
        arm = np.array([*pos[0, ball, :2].mean(0), top[2] + ARM_GAP])
    frames = np.asarray(record["pc_frames"], dtype=np.int64)
    shots = [render_frame(pos[t], cells, node_type, rig, rng, arm) for t in frames]
    fields = {
        "depth": np.stack([s.depth for s in shots]),
        "rgb": np.stack([s.rgb for s in shots]),
        "intrinsics": rig.camera.matrix,
        "depth_scale": rig.noise.depth_scale,
        "frames": frames,
    }
    return fields, np.stack([s.body for s in shots])
