"""Sensing: FPS, 2D ray casting, 2D SDF and trajectory observation, against brute force."""

from __future__ import annotations

import math

import numpy as np
import pytest
import torch

from peach.sensing import (
    Camera2D,
    cast_cameras_2d,
    cast_rays_2d,
    farthest_point_sample,
    farthest_point_sample_torch,
    observe_2d,
    sample_sdf_queries,
    sdf_targets_2d,
    signed_distance_2d,
)
from peach.sensing import fps as fps_mod

# ---------------------------------------------------------------- helpers / references


def fps_reference(points: np.ndarray, n: int, start: int = 0) -> list[int]:
    """Textbook FPS, pure Python; ties go to the lowest index; pads cyclically."""
    pts = points.tolist()
    m = min(n, len(pts))
    sel = [start]
    min_d = [math.inf] * len(pts)
    while len(sel) < m:
        last = pts[sel[-1]]
        for i, p in enumerate(pts):
            d = sum((a - b) ** 2 for a, b in zip(p, last, strict=True))
            min_d[i] = min(min_d[i], d)
        best = 0
        for i in range(len(pts)):
            if min_d[i] > min_d[best]:
                best = i
        sel.append(best)
    return [sel[k % m] for k in range(n)]


def ray_reference(a, b, origin, d):
    """Nearest hit of one ray, segment by segment (2x2 solve); None if no hit."""
    best = None
    for s in range(len(a)):
        e = b[s] - a[s]
        mat = np.array([[d[0], -e[0]], [d[1], -e[1]]])
        if abs(np.linalg.det(mat)) < 1e-12:
            continue
        t, u = np.linalg.solve(mat, a[s] - origin)
        if t > 1e-9 and 0 <= u <= 1 and (best is None or t < best[0]):
            best = (t, s)
    return best


def point_seg_dist(p, a, b):
    e = b - a
    u = np.clip(np.dot(p - a, e) / np.dot(e, e), 0.0, 1.0)
    return float(np.linalg.norm(p - (a + u * e)))


def polygon(vertices: np.ndarray, per_side: int = 1) -> tuple[np.ndarray, np.ndarray]:
    """Closed polygon as segments; each side split into ``per_side`` pieces."""
    a = []
    for v, w in zip(vertices, np.roll(vertices, -1, axis=0), strict=True):
        a.extend(v + (w - v) * k / per_side for k in range(per_side))
    a = np.array(a)
    return a, np.roll(a, -1, axis=0)


def circle_polygon(centre, radius, n):
    ang = 2 * np.pi * np.arange(n) / n
    return np.asarray(centre) + radius * np.stack([np.cos(ang), np.sin(ang)], 1)


def box_sdf(p, lo, hi):
    c, h = (np.asarray(lo) + hi) / 2, (np.asarray(hi) - lo) / 2
    q = np.abs(p - c) - h
    return np.linalg.norm(np.maximum(q, 0), axis=1) + np.minimum(q.max(1), 0)


# ---------------------------------------------------------------- FPS


@pytest.mark.parametrize("dim", [2, 3, 4])
@pytest.mark.parametrize("use_fpsample", [True, False])
def test_fps_matches_reference(dim, use_fpsample, monkeypatch):
    if not use_fpsample:
        monkeypatch.setattr(fps_mod, "fpsample", None)
    rng = np.random.default_rng(dim)
    # float32-representable inputs: fpsample computes in float32
    pts = rng.random((150, dim)).astype(np.float32).astype(np.float64)
    for start in (0, 17):
        got = farthest_point_sample(pts, 24, start=start)
        assert got.dtype == np.int64 and got.shape == (24,)
        assert got.tolist() == fps_reference(pts, 24, start)


@pytest.mark.parametrize("dim", [2, 3])
def test_fps_pads_when_too_few_points(dim):
    pts = np.random.default_rng(1).random((5, dim))
    got = farthest_point_sample(pts, 12, start=2)
    assert got.tolist() == fps_reference(pts, 12, 2)
    assert sorted(got[:5].tolist()) == list(range(5))
    assert got[5:].tolist() == got[:7].tolist()
    assert farthest_point_sample(pts, 12, start=2).tolist() == got.tolist()  # deterministic


def test_fps_torch_matches_reference():
    rng = np.random.default_rng(3)
    pts = rng.random((3, 120, 2))
    got = farthest_point_sample_torch(torch.from_numpy(pts), 20)
    assert got.shape == (3, 20) and got.dtype == torch.int64
    for b in range(3):
        assert got[b].tolist() == fps_reference(pts[b], 20)
    small = torch.from_numpy(pts[:, :4])
    padded = farthest_point_sample_torch(small, 9)
    for b in range(3):
        assert padded[b].tolist() == fps_reference(pts[b, :4], 9)


# ---------------------------------------------------------------- ray casting


def test_raycast_matches_reference_on_random_polygon():
    rng = np.random.default_rng(0)
    ang = np.sort(rng.uniform(0, 2 * np.pi, 12))
    verts = rng.uniform(0.5, 1.0, (12, 1)) * np.stack([np.cos(ang), np.sin(ang)], 1)
    a, b = polygon(verts)
    labels = np.arange(len(a))
    cam = Camera2D(position=(2.5, 0.7), look_at=(0.0, 0.0), fov_deg=70.0, n_rays=300)
    dirs = cam.rays()
    hits, lab = cast_rays_2d(a, b, labels, np.array(cam.position), dirs)
    o = np.array(cam.position)
    found = [(o + r[0] * d, r[1]) for d in dirs if (r := ray_reference(a, b, o, d)) is not None]
    ref_hits = np.array([h for h, _ in found])
    ref_lab = [s for _, s in found]
    assert len(hits) == len(ref_hits) > 100
    np.testing.assert_allclose(hits, ref_hits, atol=1e-9)
    assert lab.tolist() == ref_lab
    for p, s in zip(hits, lab, strict=True):  # hits lie on their segment
        assert point_seg_dist(p, a[s], b[s]) < 1e-9


def test_ray_that_misses_returns_nothing():
    a, b = polygon(np.array([[0.0, 0.0], [1.0, 0.0], [1.0, 1.0], [0.0, 1.0]]))
    hits, lab = cast_rays_2d(a, b, np.zeros(4, int), np.array([3.0, 3.0]), np.array([[1.0, 0.2]]))
    assert hits.shape == (0, 2) and lab.shape == (0,)
    # pointing at the square: one hit, on the near side
    hits, _ = cast_rays_2d(a, b, np.zeros(4, int), np.array([3.0, 0.5]), np.array([[-1.0, 0.0]]))
    np.testing.assert_allclose(hits, [[1.0, 0.5]])


def test_camera_rays_and_fusion():
    cam = Camera2D(position=(0.0, 0.0), look_at=(0.0, 1.0), fov_deg=90.0, n_rays=101)
    d = cam.rays()
    np.testing.assert_allclose(np.linalg.norm(d, axis=1), 1.0)
    ang = np.degrees(np.arctan2(d[:, 1], d[:, 0]))
    np.testing.assert_allclose([ang.min(), ang.max()], [45.0, 135.0])
    full = Camera2D((0.0, 0.0), (1.0, 0.0), fov_deg=360.0, n_rays=8).rays()
    assert len(np.unique(np.round(full, 9), axis=0)) == 8  # no duplicate at +-180
    # A square seen from one side shows one face only; two opposite cameras see both.
    a, b = polygon(np.array([[0.0, 0.0], [1.0, 0.0], [1.0, 1.0], [0.0, 1.0]]))
    left = Camera2D((-3.0, 0.5), (0.5, 0.5), 40.0, 256)
    right = Camera2D((4.0, 0.5), (0.5, 0.5), 40.0, 256)
    h1, _ = cast_cameras_2d(a, b, np.zeros(4, int), [left])
    h2, _ = cast_cameras_2d(a, b, np.zeros(4, int), [left, right])
    assert np.allclose(h1[:, 0], 0.0)
    assert np.isclose(h2[:, 0], 0.0).any() and np.isclose(h2[:, 0], 1.0).any()


# ---------------------------------------------------------------- SDF


def test_sdf_unit_square_and_sign():
    a, b = polygon(np.array([[0.0, 0.0], [1.0, 0.0], [1.0, 1.0], [0.0, 1.0]]), per_side=3)
    q = np.random.default_rng(0).uniform(-1, 2, (500, 2))
    np.testing.assert_allclose(signed_distance_2d(q, a, b), box_sdf(q, [0, 0], [1, 1]), atol=1e-12)
    assert signed_distance_2d(np.array([[0.5, 0.5]]), a, b)[0] == pytest.approx(-0.5)
    # orientation of the segments does not matter
    np.testing.assert_allclose(signed_distance_2d(q, b, a), box_sdf(q, [0, 0], [1, 1]), atol=1e-12)


def test_sdf_circle_polygon():
    n, r = 720, 0.3
    verts = circle_polygon((0.2, -0.1), r, n)
    a, b = polygon(verts)
    q = np.random.default_rng(1).uniform(-1, 1, (400, 2))
    exact = np.linalg.norm(q - [0.2, -0.1], axis=1) - r
    # polygon lies within r(1 - cos(pi/n)) of the circle
    np.testing.assert_allclose(
        signed_distance_2d(q, a, b), exact, atol=r * (1 - np.cos(np.pi / n)) + 1e-12
    )


def test_sdf_concave_l_shape_vs_brute_force():
    verts = np.array([[0, 0], [2, 0], [2, 1], [1, 1], [1, 2], [0, 2]], dtype=float)
    a, b = polygon(verts)
    q = np.random.default_rng(2).uniform(-0.5, 2.5, (300, 2))
    q = np.concatenate([q, [[1.0, 0.5], [0.5, 1.0], [1.5, 1.5]]])  # on a vertex's line; notch
    dist = np.array([min(point_seg_dist(p, a[s], b[s]) for s in range(len(a))) for p in q])
    inside = ((q[:, 0] > 0) & (q[:, 0] < 2) & (q[:, 1] > 0) & (q[:, 1] < 1)) | (
        (q[:, 0] > 0) & (q[:, 0] < 1) & (q[:, 1] > 0) & (q[:, 1] < 2)
    )
    np.testing.assert_allclose(
        signed_distance_2d(q, a, b), np.where(inside, -dist, dist), atol=1e-12
    )


def test_sdf_query_sampling_proportions():
    a, b = polygon(np.array([[0.0, 0.0], [1.0, 0.0], [1.0, 1.0], [0.0, 1.0]]))
    lo, hi, sigma = np.array([-1.0, -1.0]), np.array([2.0, 2.0]), 0.01
    q = sample_sdf_queries(np.random.default_rng(0), a, b, lo, hi, 600, near_sigma=sigma)
    assert q.shape == (600, 2)
    d = np.abs(signed_distance_2d(q, a, b))
    near, far = d[:400], q[400:]
    assert near.max() < 5 * sigma
    assert np.all((far >= lo) & (far <= hi))
    assert np.mean(d[400:] < 5 * sigma) < 0.2  # uniform points are mostly away from the boundary
    # near points spread over all four sides (uniform by length)
    assert min(np.sum(np.abs(q[:400, 1]) < 0.05), np.sum(np.abs(q[:400, 0] - 1) < 0.05)) > 50
    q2 = sample_sdf_queries(np.random.default_rng(0), a, b, lo, hi, 600, near_sigma=sigma)
    np.testing.assert_array_equal(q, q2)
    assert (
        sample_sdf_queries(np.random.default_rng(0), a, b, lo, hi, 9, 0.0, near_sigma=sigma).min()
        >= -1
    )


# ---------------------------------------------------------------- observation


def _moving_scene(t: int = 7):
    sq = polygon(np.array([[0.0, 0.0], [1.0, 0.0], [1.0, 1.0], [0.0, 1.0]]), per_side=5)[0]
    circ = circle_polygon((0.5, 2.0), 0.4, 24)
    frames = []
    for k in range(t):
        frames.append(np.concatenate([sq + [0.1 * k, 0.0], circ + [0.0, -0.05 * k]]))
    mesh_pos = np.array(frames, dtype=np.float32)
    n_sq, n_c = len(sq), len(circ)
    sq_edges = np.stack([np.arange(n_sq), (np.arange(n_sq) + 1) % n_sq], 1)
    c_edges = n_sq + np.stack([np.arange(n_c), (np.arange(n_c) + 1) % n_c], 1)
    return mesh_pos, sq_edges, c_edges


def test_observe_2d_moving_square_and_circle():
    mesh_pos, sq_edges, c_edges = _moving_scene()
    cams = [
        Camera2D((-2.0, 1.0), (0.5, 1.0), 80.0, 1024),
        Camera2D((3.5, 1.0), (0.5, 1.0), 80.0, 1024),
    ]
    bodies = [(sq_edges, 0), (c_edges, 1)]
    pc_pos, pc_type, pc_frames = observe_2d(
        mesh_pos, bodies, cams, 64, rng=np.random.default_rng(0)
    )
    assert pc_pos.shape == (4, 64, 2) and pc_pos.dtype == np.float32
    assert pc_type.shape == (4, 64) and pc_type.dtype == np.int8
    assert pc_frames.dtype == np.int32 and pc_frames.tolist() == [0, 2, 4, 6]
    for k, f in enumerate(pc_frames):
        pos = mesh_pos[f].astype(np.float64)
        assert set(pc_type[k].tolist()) == {0, 1}
        all_e = np.concatenate([sq_edges, c_edges])
        a, b = pos[all_e[:, 0]], pos[all_e[:, 1]]
        for p, lab in zip(pc_pos[k].astype(np.float64), pc_type[k], strict=True):
            edges = sq_edges if lab == 0 else c_edges
            assert min(point_seg_dist(p, pos[i], pos[j]) for i, j in edges) < 1e-5
            # visible: from some camera, the first hit towards p is p itself
            seen = False
            for cam in cams:
                o = np.array(cam.position)
                h, _ = cast_rays_2d(a, b, np.zeros(len(a)), o, (p - o)[None])
                seen |= len(h) == 1 and np.linalg.norm(h[0] - p) < 1e-4
            assert seen
    again = observe_2d(mesh_pos, bodies, cams, 64, rng=np.random.default_rng(0))
    np.testing.assert_array_equal(again[0], pc_pos)
    # fewer hits than points: padding by repetition keeps the shape
    few = observe_2d(mesh_pos, bodies, [Camera2D((-2.0, 0.5), (0.5, 0.5), 5.0, 10)], 32)
    assert few[0].shape == (4, 32, 2) and len(np.unique(few[0][0], axis=0)) <= 10


def test_sdf_targets_2d_object_only():
    mesh_pos, sq_edges, _ = _moving_scene()
    frames = np.array([0, 2, 4, 6], dtype=np.int32)
    q, v = sdf_targets_2d(
        mesh_pos, sq_edges, frames, 90, [-1.0, -1.0], [3.0, 3.0], 0.02, np.random.default_rng(0)
    )
    assert q.shape == (4, 90, 2) and q.dtype == np.float32
    assert v.shape == (4, 90) and v.dtype == np.float32
    for k, f in enumerate(frames):
        exact = box_sdf(q[k].astype(np.float64), [0.1 * f, 0.0], [1 + 0.1 * f, 1.0])
        np.testing.assert_allclose(v[k], exact, atol=1e-5)
    assert (v < 0).any() and (v > 0).any()
