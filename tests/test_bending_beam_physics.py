"""Bending Beam physics against independent references (beam theory, the elastica, the
Kelvin-Voigt creep law) and the layout of generated records."""

from __future__ import annotations

import h5py
import numpy as np
import pytest
from conftest import run_cli

from peach.data.format import check_trajectory
from peach.fem import StVenantKirchhoffP2, element_dofs, p2_mesh
from peach.sensing import observe_2d
from peach_plugins.scenes.bending_beam import CAMERAS, BendingBeam
from peach_plugins.scenes.bending_beam.physics import (
    T_PEAK,
    T_ZERO,
    beam_mesh,
    load_history,
    simulate_beam,
)


def _step(t):
    return np.asarray(np.asarray(t) > 0, dtype=np.float64)


def _ramp(t):
    return np.asarray(t, dtype=np.float64)


def _static_tip(young, nu, length, height, mesh_size, force, n_steps=1):
    """Elastic (tau = 0) equilibrium tip displacement [2] after ``n_steps`` load increments."""
    out = simulate_beam(
        young, nu, 0.0, length, height, mesh_size, force,
        n_frames=n_steps + 1, steps_per_frame=1, duration=1.0, history=_ramp,
    )  # fmt: skip
    return out["tip"][-1]


def test_svk_gradient_and_hessian_match_finite_differences():
    nodes, cells = beam_mesh(1.2, 0.3, 0.2)
    nodes2, cells2, _ = p2_mesh(nodes, cells)
    mat = StVenantKirchhoffP2(nodes2, cells2, 2.0, 0.3)
    rng = np.random.default_rng(0)
    u = 0.05 * rng.standard_normal(nodes2.shape)
    s_hist = 0.1 * rng.standard_normal((len(cells2), mat.n_q, 3))
    d = rng.standard_normal(nodes2.shape)
    g, h, _ = mat.gradient_hessian(u, 1.7, s_hist)
    dofs = element_dofs(cells2)
    grad = np.bincount(dofs.ravel(), g.ravel(), minlength=nodes2.size)
    eps = 1e-6
    fd = (mat.energy(u + eps * d, 1.7, s_hist) - mat.energy(u - eps * d, 1.7, s_hist)) / (2 * eps)
    assert np.isclose(fd, grad @ d.ravel(), rtol=1e-7)
    gp = mat.gradient_hessian(u + eps * d, 1.7, s_hist)[0]
    gm = mat.gradient_hessian(u - eps * d, 1.7, s_hist)[0]
    hd = np.einsum("fde,fe->fd", h, d.reshape(-1)[dofs])
    assert np.abs((gp - gm) / (2 * eps) - hd).max() < 1e-6 * np.abs(hd).max()


# the scene's mean element size (50 x 2 quads) and the small preset's 3x one (17 x 2)
MESHES = pytest.mark.parametrize("mesh_size,tol", [(0.2, 3e-3), (0.6, 1e-2)])


@MESHES
@pytest.mark.parametrize("nu", [0.0, 0.3, 0.45])
def test_small_load_tip_deflection_matches_timoshenko(nu, mesh_size, tol):
    # P2 does not lock (P1 would be 44 % stiff on the 50 x 2 mesh)
    young, length, height, load = 1.0, 10.0, 0.3, 1e-9
    tip = _static_tip(young, nu, length, height, mesh_size, (0.0, -load))
    inertia, shear = height**3 / 12, young / (2 * (1 + nu))
    ref = load * length**3 / (3 * young * inertia) + load * length / (5 / 6 * shear * height)
    assert -tip[1] / ref == pytest.approx(1.0, abs=tol)


@pytest.mark.parametrize("mesh_size", [0.2, 0.6])
@pytest.mark.parametrize("alpha,ref", [(1.0, 0.3017), (3.0, 0.6033), (10.0, 0.8106)])
def test_large_deflection_matches_the_elastica(alpha, ref, mesh_size):
    # dead vertical end load P with P L^2 / EI = alpha; tip deflection / L of the elastica
    young, length, height = 1.0, 10.0, 0.3
    load = alpha * young * height**3 / 12 / length**2
    tip = _static_tip(young, 0.3, length, height, mesh_size, (0.0, -load), n_steps=10)
    assert -tip[1] / length == pytest.approx(ref, rel=4e-3)
    assert tip[0] < 0  # the tip moves towards the clamp


def test_creep_under_a_step_load_follows_kelvin_voigt():
    # linear range (small load): delta(t) = delta_inf (1 - exp(-t / tau))
    young, nu, tau, geo, force = 1.5, 0.2, 0.2, (5.0, 0.3, 0.25), (0.0, -1e-8)
    delta_inf = _static_tip(young, nu, *geo, force)[1]
    out = simulate_beam(
        young, nu, tau, *geo, force,
        n_frames=41, steps_per_frame=10, duration=1.0, history=_step,
    )  # fmt: skip
    ref = delta_inf * (1 - np.exp(-out["times"] / tau))
    assert np.abs(out["tip"][:, 1] - ref).max() < 1e-3 * abs(delta_inf)
    assert out["tip"][0, 1] == 0.0


def test_halving_the_time_step_changes_the_trajectory_by_less_than_1e_3():
    # the fastest relaxation and the largest deflection: softest beam, full load; a coarser
    # mesh than the scene's (the criterion is about time; on the scene's 0.2 mesh the change
    # from 4 to 8 steps per frame measured 4e-5, see docs/scenes/bending_beam.md)
    args = (0.5, 0.3, 0.05, 11.0, 0.3, 0.5, (1e-7, -3e-5))
    a = simulate_beam(*args, steps_per_frame=4)
    b = simulate_beam(*args, steps_per_frame=8)
    scale = np.abs(b["tip"]).max()
    assert scale > 3.0  # a large deflection
    assert np.abs(a["mesh_pos"] - b["mesh_pos"]).max() < 1e-3 * scale


def test_trajectory_layout_load_and_clamp():
    young, nu, tau, force = 1.0, 0.3, 0.3, (5e-8, 2e-5)
    out = simulate_beam(young, nu, tau, 10.0, 0.3, 0.5, force, steps_per_frame=1)
    pos, cells, nt, load = out["mesh_pos"], out["cells"], out["node_type"], out["node_load"]
    T, N = 100, pos.shape[1]
    assert pos.shape == (T, N, 2) and pos.dtype == np.float32
    assert cells.dtype == np.int32 and cells.max() == N - 1 and nt.dtype == np.int8
    assert load.shape == (T, N, 2) and load.dtype == np.float32
    clamped = nt == 1
    assert np.array_equal(clamped, np.isclose(pos[0, :, 0], 0.0)) and clamped.sum() == 3
    assert np.array_equal(pos[:, clamped], np.broadcast_to(pos[0, clamped], (T, 3, 2)))
    # the load: on the right edge only, total = target x history, zero at both ends
    right = np.isclose(pos[0, :, 0], pos[0, :, 0].max())
    assert np.all(load[:, ~right] == 0)
    assert np.allclose(load.sum(1), load_history(out["times"])[:, None] * force, rtol=1e-5)
    k_peak = int(np.argmin(np.abs(out["times"] - T_PEAK)))
    assert np.allclose(load[k_peak].sum(0), force, rtol=1e-3)
    assert np.all(load[out["times"] >= T_ZERO] == 0) and np.all(load[0] == 0)
    # deflects upwards under an upward load; lags the load (tau); creeps back after T_ZERO
    tip = out["tip"][:, 1]
    assert tip.max() > 0.1 and np.argmax(tip) > k_peak
    assert abs(tip[-1]) < 0.2 * tip.max()


def test_cameras_see_top_and_bottom_at_the_largest_deflection():
    # longest, softest beam under the largest downward load (tip ~ 0.7 L below the axis)
    out = simulate_beam(0.5, 0.3, 0.05, 13.0, 0.29, 0.5, (0.0, -3e-5), steps_per_frame=1)
    pos = out["mesh_pos"].astype(np.float64)
    assert -out["tip"][:, 1].min() > 0.6 * 13.0
    bnd = out["boundary"]
    pc, _, frames = observe_2d(pos, [(bnd, 0)], list(CAMERAS), 512, rng=np.random.default_rng(0))
    x0 = pos[0]
    top = bnd[np.isclose(x0[bnd, 1], x0[:, 1].max()).all(1)]
    bottom = bnd[np.isclose(x0[bnd, 1], x0[:, 1].min()).all(1)]
    for k, f in enumerate(frames):
        for face in (top, bottom):
            a, b = pos[f, face[:, 0]], pos[f, face[:, 1]]
            d = b - a
            t = np.clip(np.einsum("psi,si->ps", pc[k][:, None] - a, d) / (d * d).sum(1), 0, 1)
            dist = np.linalg.norm(a + t[..., None] * d - pc[k][:, None], axis=2).min(1)
            assert np.count_nonzero(dist < 1e-4) > 50, (f, face[0])


def test_scene_record_is_valid_and_deterministic():
    scene = BendingBeam()
    preset = scene.presets["tiny"]
    params = scene.sample_params(np.random.default_rng(3), "train", preset)
    lo, hi = zip(*(scene.param_ranges[n] for n in scene.param_names), strict=True)
    assert np.all(params >= lo) and np.all(params <= hi)
    rec = scene.generate_trajectory(params, np.random.default_rng(4), preset)
    check_trajectory(rec, 2, "bending_beam")
    assert np.all(rec["pc_type"] == 0) and rec["pc_pos"].shape == (50, 64, 2)
    assert np.array_equal(rec["pc_frames"], np.arange(0, 100, 2))
    inside = rec["sdf_value"] < 0
    assert 0 < inside.mean() < 0.5
    again = scene.generate_trajectory(params, np.random.default_rng(4), preset)
    for key, value in rec.items():
        assert np.array_equal(value, again[key]), key


def test_tiny_preset_end_to_end(tmp_path):
    run_cli(
        "peach-data", "scene=bending_beam", "preset=tiny", f"data_dir={tmp_path}",
        "jobs=1", "progress=false",
    )  # fmt: skip
    with h5py.File(tmp_path / "bending_beam" / "tiny" / "train.h5", "r") as f:
        assert list(f.attrs["param_names"]) == list(BendingBeam.param_names)
        assert len(f) == 3 and len(f["task_00000"]) == 3
        n_nodes = {f[f"task_00000/traj_{j:02d}/mesh_pos"].shape[1] for j in range(3)}
        assert len(n_nodes) > 1  # geometry and mesh differ between trajectories of a task
        g = f["task_00000/traj_00"]
        assert g["node_load"].shape == g["mesh_pos"].shape
