"""3D sensing: pinhole ray casting, observation of trajectories and SDF of open surfaces,
against analytic geometry."""

from __future__ import annotations

import numpy as np
import pytest
import trimesh

from peach.sensing import (
    Camera3D,
    cast_cameras_3d,
    observe_3d,
    raycast3d,
    sample_sdf_queries_3d,
    sdf_targets_3d,
    signed_distance_3d,
)

# ---------------------------------------------------------------- geometry helpers


def grid_sheet(n: int = 9, half: float = 1.0) -> tuple[np.ndarray, np.ndarray]:
    """Flat n x n sheet on [-half, half]^2 at z = 0, triangles CCW seen from +z (normals up)."""
    s = np.linspace(-half, half, n)
    x, y = np.meshgrid(s, s, indexing="xy")
    v = np.stack([x.ravel(), y.ravel(), np.zeros(n * n)], 1)
    j, i = np.meshgrid(np.arange(n - 1), np.arange(n - 1), indexing="ij")
    a = (j * n + i).ravel()
    f = np.concatenate([np.stack([a, a + 1, a + n + 1], 1), np.stack([a, a + n + 1, a + n], 1)])
    return v, f


def sort_rows(x: np.ndarray) -> np.ndarray:
    """Rows in a fixed order (round-off ties broken by rounding), to compare hit sets."""
    return x[np.lexsort(np.round(x, 8).T[::-1])]


def rotation(axis, angle) -> np.ndarray:
    k = np.asarray(axis, float) / np.linalg.norm(axis)
    kx = np.array([[0, -k[2], k[1]], [k[2], 0, -k[0]], [-k[1], k[0], 0]])
    return np.eye(3) + np.sin(angle) * kx + (1 - np.cos(angle)) * kx @ kx


DOWN = Camera3D(position=(0.0, 0.0, 2.0), look_at=(0.0, 0.0, 0.0), up=(0, 1, 0), fov_deg=40.0,
                width=24, height=18)  # fmt: skip


# ---------------------------------------------------------------- cameras and ray casting


def test_camera_rays_unit_and_centred():
    d = DOWN.rays()
    assert d.shape == (24 * 18, 3)
    np.testing.assert_allclose(np.linalg.norm(d, axis=1), 1.0)
    np.testing.assert_allclose(d.mean(0), [0, 0, -np.mean(-d[:, 2])], atol=1e-12)
    # vertical field of view: extreme pixel centres at +-(fov/2) minus half a pixel
    half = np.tan(np.deg2rad(20.0))
    y = d[:, 1] / -d[:, 2]
    np.testing.assert_allclose(y.max(), half * (1 - 1 / 18))
    with pytest.raises(ValueError, match="parallel"):
        Camera3D((0, 0, 1), (0, 0, 0), up=(0, 0, 1)).rays()
    with pytest.raises(ValueError, match="coincide"):
        Camera3D((0, 0, 0), (0, 0, 0)).rays()


def test_plane_hits_exact_and_complete():
    v, f = grid_sheet(5, half=5.0)  # covers the whole field of view
    hits, lab = cast_cameras_3d(v, f, np.zeros(len(f), np.int8), [DOWN])
    assert len(hits) == 24 * 18 and lab.dtype == np.int8 and not lab.any()
    np.testing.assert_allclose(hits[:, 2], 0.0, atol=1e-12)
    # analytic hit of every pixel ray on z = 0, compared as sets (Embree's order may differ)
    d = DOWN.rays()
    expect = np.array(DOWN.position) + d * (2.0 / -d[:, 2:3])
    np.testing.assert_allclose(sort_rows(hits), sort_rows(expect), atol=1e-9)


def test_sphere_hits_on_surface_and_count():
    s = trimesh.creation.icosphere(subdivisions=4, radius=1.0)
    cam = Camera3D(position=(0.0, -4.0, 0.0), look_at=(0, 0, 0), fov_deg=40.0, width=40, height=30)
    hits, _ = cast_cameras_3d(s.vertices, s.faces, np.zeros(len(s.faces), np.int8), [cam])
    r = np.linalg.norm(hits, axis=1)
    assert r.max() <= 1.0 + 1e-9 and r.min() > 0.995  # on the faceted sphere (chord sagitta)
    assert (hits[:, 1] < 0).all()  # only the near hemisphere is seen
    # analytic ray-sphere test: |o x d| < 1 hits the unit sphere
    d = cam.rays()
    miss_dist = np.linalg.norm(np.cross(np.array(cam.position), d), axis=1)
    assert abs(len(hits) - int((miss_dist < 1.0).sum())) <= 0.02 * len(hits)


def test_near_body_occludes_far_body_and_labels():
    far_v, far_f = grid_sheet(3, half=5.0)
    near_v, near_f = grid_sheet(3, half=0.3)
    near_v = near_v + [0.0, 0.0, 1.0]
    v = np.concatenate([far_v, near_v])
    f = np.concatenate([far_f, near_f + len(far_v)])
    lab = np.concatenate([np.zeros(len(far_f)), np.ones(len(near_f))]).astype(np.int8)
    hits, hl = cast_cameras_3d(v, f, lab, [DOWN])
    assert len(hits) == 24 * 18
    # rays through the near square (|x|, |y| < 0.3 at z = 1) stop there, label 1
    on_near = np.isclose(hits[:, 2], 1.0)
    np.testing.assert_array_equal(hl, on_near.astype(np.int8))
    assert (np.abs(hits[on_near, :2]) <= 0.3 + 1e-12).all()
    behind = (np.abs(hits[~on_near, :2] / 2.0) < 0.3).all(1)  # far hits whose ray meets z=1 inside
    assert not behind.any()
    assert on_near.sum() > 10 and (~on_near).sum() > 10


def test_jitter_and_determinism_and_fallback(monkeypatch):
    v, f = grid_sheet(5, half=5.0)
    lab = np.zeros(len(f), np.int8)
    h1, _ = cast_cameras_3d(v, f, lab, [DOWN], np.random.default_rng(3))
    h2, _ = cast_cameras_3d(v, f, lab, [DOWN], np.random.default_rng(3))
    h0, _ = cast_cameras_3d(v, f, lab, [DOWN])
    np.testing.assert_array_equal(h1, h2)
    assert not np.allclose(np.sort(h1[:, 0]), np.sort(h0[:, 0]))
    # numpy fallback: one warning, same hits
    import trimesh.ray

    monkeypatch.setattr(trimesh.ray, "has_embree", False)
    monkeypatch.setattr(raycast3d, "_warned_no_embree", False)
    with pytest.warns(RuntimeWarning, match="embreex"):
        hf, _ = cast_cameras_3d(v, f, lab, [DOWN])
    np.testing.assert_allclose(sort_rows(hf), sort_rows(h0), atol=1e-9)


# ---------------------------------------------------------------- observation


def test_observe_3d_shapes_fps_and_determinism():
    v, f = grid_sheet(7, half=0.5)
    t = np.linspace(0, 1, 5)
    pos = np.repeat(v[None], 5, axis=0)
    pos[:, :, 2] = 0.2 * t[:, None] * (1 - v[:, 0] ** 2 - v[:, 1] ** 2)
    args = (pos, [(f, 0)], [DOWN], 100)
    pc, pt, fr = observe_3d(*args, every=2, rng=np.random.default_rng(0))
    assert pc.shape == (3, 100, 3) and pc.dtype == np.float32
    assert pt.shape == (3, 100) and pt.dtype == np.int8 and not pt.any()
    np.testing.assert_array_equal(fr, [0, 2, 4])
    assert fr.dtype == np.int32
    pc2, _, _ = observe_3d(*args, every=2, rng=np.random.default_rng(0))
    np.testing.assert_array_equal(pc, pc2)
    # points lie on the deformed sheet (here z is a known function of x, y)
    z = 0.2 * t[fr][:, None] * (1 - pc[..., 0] ** 2 - pc[..., 1] ** 2)
    assert np.abs(pc[..., 2] - z).max() < 0.02  # flat triangles vs the smooth bump
    # more points than hits: every hit, then repeated
    few = Camera3D((0, 0, 2), (0, 0, 0), up=(0, 1, 0), fov_deg=20, width=4, height=3)
    pc3, _, _ = observe_3d(pos, [(f, 0)], [few], 40, rng=None)
    assert len(np.unique(pc3[0], axis=0)) == 12
    with pytest.raises(ValueError, match="no camera ray hits"):
        observe_3d(pos, [(f, 0)], [Camera3D((0, 0, 2), (0, 0, 3), up=(0, 1, 0))], 10)


# ---------------------------------------------------------------- SDF of open surfaces


def test_sdf_flat_sheet_analytic():
    v, f = grid_sheet(9, half=1.0)
    rng = np.random.default_rng(1)
    q = np.concatenate([rng.uniform(-0.95, 0.95, (200, 2)), rng.uniform(-1, 1, (200, 1))], 1)
    np.testing.assert_allclose(signed_distance_3d(q, v, f), q[:, 2], atol=1e-12)
    # beyond the rim: distance to the rim, sign = side of the sheet's plane
    out = np.array([[1.5, 0.1, 0.3], [1.5, 0.1, -0.3], [1.3, 1.4, -0.2], [-2.0, 0.0, 1e-3]])
    d = np.array([np.hypot(0.5, 0.3), -np.hypot(0.5, 0.3), -np.sqrt(0.09 + 0.16 + 0.04), 1.0])
    np.testing.assert_allclose(signed_distance_3d(out, v, f), d, atol=1e-6)
    # flipping the triangles flips the sign
    np.testing.assert_allclose(signed_distance_3d(q, v, f[:, ::-1]), -q[:, 2], atol=1e-12)
    # vertices of another body (not in ``faces``) change nothing, even right at the queries
    extra = np.concatenate([v, q[:50] + 1e-3])
    np.testing.assert_allclose(signed_distance_3d(q, extra, f), q[:, 2], atol=1e-12)


def test_sdf_tilted_plane_and_ridge():
    v, f = grid_sheet(9, half=1.0)
    rot = rotation([1.0, 2.0, 0.5], 0.7)
    origin = np.array([0.3, -0.2, 0.5])
    vt = v @ rot.T + origin
    rng = np.random.default_rng(2)
    local = np.concatenate([rng.uniform(-0.9, 0.9, (300, 2)), rng.uniform(-0.8, 0.8, (300, 1))], 1)
    q = local @ rot.T + origin
    np.testing.assert_allclose(signed_distance_3d(q, vt, f), local[:, 2], atol=1e-12)
    # a convex ridge (roof): points right above/below the ridge line are closest to the
    # shared edge, where the two faces' normals disagree in x; the edge pseudo-normal does not
    roof = np.array([[-1, -1, 0], [0, -1, 0.5], [1, -1, 0], [-1, 1, 0], [0, 1, 0.5], [1, 1, 0]])
    rf = np.array([[0, 1, 4], [0, 4, 3], [1, 2, 5], [1, 5, 4]])
    q = np.array([[0.0, 0.0, 0.9], [0.0, 0.3, 0.2], [0.01, -0.5, 0.45], [-0.01, 0.5, 0.55]])
    expect = np.array([0.4, -0.3 * np.cos(np.arctan(0.5)), -0.05, 0.05])
    got = signed_distance_3d(q, roof, rf)
    np.testing.assert_allclose(np.sign(got), np.sign(expect))
    np.testing.assert_allclose(got[:2], expect[:2], atol=1e-12)


def test_sdf_distance_matches_trimesh_on_bumpy_surface():
    v, f = grid_sheet(11, half=1.0)
    v[:, 2] = 0.3 * np.sin(2 * v[:, 0]) * np.cos(3 * v[:, 1])
    q = np.random.default_rng(4).uniform([-1.5, -1.5, -1], [1.5, 1.5, 1], (300, 3))
    mesh = trimesh.Trimesh(v, f, process=False)
    _, dist, tri = trimesh.proximity.closest_point(mesh, q)
    got = signed_distance_3d(q, v, f)
    np.testing.assert_allclose(np.abs(got), dist, atol=1e-9)
    # where the closest point is well inside a face, the sign is that face's normal side
    cp, _, _ = trimesh.proximity.closest_point(mesh, q)
    side = np.sign(((q - cp) * mesh.face_normals[tri]).sum(1))
    inner = dist > 1e-6
    agree = np.mean(np.sign(got[inner]) == side[inner])
    assert agree > 0.97  # the rest: closest point on an edge/vertex, resolved by pseudo-normal


def test_sdf_targets_3d_layout_and_determinism():
    v, f = grid_sheet(7, half=0.5)
    pos = np.repeat(v[None], 4, axis=0)
    pos[:, :, 2] = np.linspace(0, 0.1, 4)[:, None] * np.cos(np.pi * v[:, 0])
    box = (np.array([-0.6, -0.6, -0.2]), np.array([0.6, 0.6, 0.3]))
    frames = np.array([0, 2], np.int32)
    out = [sdf_targets_3d(pos, f, frames, 30, *box, 0.01, np.random.default_rng(5)) for _ in "ab"]
    (q, s), (q2, s2) = out
    assert q.shape == (2, 30, 3) and s.shape == (2, 30)
    assert q.dtype == np.float32 and s.dtype == np.float32
    np.testing.assert_array_equal(q, q2)
    np.testing.assert_array_equal(s, s2)
    # values at the stored float32 queries; 20 near-surface queries first (|sdf| small)
    for k, fr in enumerate(frames):
        np.testing.assert_allclose(s[k], signed_distance_3d(q[k], pos[fr], f), atol=1e-7)
    assert np.abs(s[:, :20]).max() < 0.05
    far = q[:, 20:]
    assert (far >= box[0] - 1e-6).all() and (far <= box[1] + 1e-6).all()
    with pytest.raises(ValueError, match="box"):
        sample_sdf_queries_3d(np.random.default_rng(), v, f, box[1], box[0], 10, near_sigma=0.1)
