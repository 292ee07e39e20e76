"""Physics references for the Trampoline scene: membrane modes, Prony relaxation, ballistic
flight, hard contact (no penetration, momentum), energy bound, rigid ball, record layout."""

from __future__ import annotations

import h5py
import numpy as np
import pytest
from conftest import run_cli

from peach_plugins.scenes.trampoline import DIAMETERS, N_GRID, Trampoline, mass_bounds
from peach_plugins.scenes.trampoline.ball import closest_points, sphere_contact
from peach_plugins.scenes.trampoline.explicit import Ball, integrate, max_frequency
from peach_plugins.scenes.trampoline.membrane import (
    Membrane,
    grid_with_centres,
    prestretch_stress,
)
from peach_plugins.scenes.trampoline.physics import (
    DENSITY,
    FRAME_DT,
    GRAVITY,
    LEAD_FRAMES,
    SIZE,
    SIZE_REF,
    simulate_trampoline,
)
from peach_plugins.scenes.trampoline.prony import Prony

STRETCH = SIZE / SIZE_REF


def _sheet(n: int, young: float, thickness: float):
    ref, cells, boundary = grid_with_centres(n, SIZE_REF)
    mem = Membrane(ref, cells, young, thickness, DENSITY)
    x0 = np.concatenate([STRETCH * ref, np.zeros((len(ref), 1))], axis=1)
    return mem, x0, ~boundary


def test_grid_counts_orientation_and_mass():
    ref, cells, boundary = grid_with_centres(N_GRID, SIZE_REF)
    assert N_GRID == 25 and ref.shape == (1301, 2) and cells.shape == (2500, 3)
    assert boundary.sum() == 4 * 25
    mem = Membrane(ref, cells, 3e6, 0.3e-3, DENSITY)  # raises on clockwise cells
    assert np.isclose(mem.area.sum(), SIZE_REF**2)
    assert np.isclose(mem.mass.sum(), DENSITY * 0.3e-3 * SIZE_REF**2)
    # node spacing (centre to corner) at the pre-stretch: below the smallest ball radius
    spacing = STRETCH * SIZE_REF / N_GRID / np.sqrt(2)
    assert spacing < DIAMETERS[0] / 2


def test_forces_are_the_energy_gradient_and_prestretch_is_equilibrium():
    mem, x0, free = _sheet(4, 2e6, 0.2e-3)
    rng = np.random.default_rng(0)
    x = x0 + 0.01 * rng.standard_normal(x0.shape)
    f = mem.forces(*_elastic(mem, x))
    eps = 1e-7
    for i, k in [(7, 0), (12, 2), (20, 1)]:
        d = np.zeros_like(x)
        d[i, k] = eps
        fd = -(mem.energy(x + d) - mem.energy(x - d)) / (2 * eps)
        assert np.isclose(f[i, k], fd, rtol=1e-5, atol=1e-9)
    # the uniformly pre-stretched flat sheet is in equilibrium (free nodes feel no force)
    f0 = mem.forces(*_elastic(mem, x0))
    assert np.abs(f0[free]).max() < 1e-9 * np.abs(f0).max()
    # incompressibility: thickness stretch lambda^-2, Cauchy stress mu (lambda^2 - lambda^-4)
    assert np.allclose(mem.thickness_stretch(x0), STRETCH**-2)
    s11 = mem.elastic_stress(*mem.deformation(x0))[:, 0]
    cauchy = STRETCH**2 * s11  # sigma = F S F^T (J = 1 with the thickness stretch)
    assert np.allclose(cauchy, prestretch_stress(2e6, STRETCH))


def _elastic(mem: Membrane, x: np.ndarray):
    f1, f2 = mem.deformation(x)
    return f1, f2, mem.elastic_stress(f1, f2)


def test_membrane_11_mode_frequency():
    """(1,1) mode of the pre-stretched square: omega = sqrt(2) pi c_t / a, c_t^2 = sigma / rho."""
    young = 3e6
    mem, x0, free = _sheet(24, young, 0.3e-3)
    a = SIZE
    X, Y = x0[:, 0] + a / 2, x0[:, 1] + a / 2
    x = x0.copy()
    x[:, 2] = 1e-5 * np.sin(np.pi * X / a) * np.sin(np.pi * Y / a)  # small: linear regime
    h = 0.9 * 2.0 / max_frequency(mem, x0, free)
    c_t = np.sqrt(prestretch_stress(young, STRETCH) / DENSITY)
    omega = np.sqrt(2.0) * np.pi * c_t / a
    n = int(2.2 * 2 * np.pi / omega / h)
    prony = Prony(0.0, 1.0, h, mem.elastic_stress(*mem.deformation(x)), relaxed=False)
    tr = integrate(mem, prony, x, np.zeros_like(x), free, h, np.arange(n + 1))
    centre = int(np.argmin(np.abs(X - a / 2) + np.abs(Y - a / 2)))
    w = tr["x"][:, centre, 2]
    # period from the first and last downward zero crossings (linear interpolation)
    s = np.flatnonzero((w[:-1] > 0) & (w[1:] <= 0))
    tz = (s + w[s] / (w[s] - w[s + 1])) * h
    period = (tz[-1] - tz[0]) / (len(tz) - 1)
    assert len(tz) >= 2
    assert abs(2 * np.pi / period / omega - 1) < 5e-3


@pytest.mark.parametrize("g,tau", [(0.3, 0.05), (0.01, 2.0)])
def test_prony_step_strain_relaxation(g, tau):
    """A stretch applied in one short step and held: S(t) / S(0+) = 1 - g (1 - exp(-t/tau))."""
    mem, x0, _ = _sheet(2, 2e6, 0.2e-3)
    ref = np.concatenate([mem.ref, np.zeros((len(mem.ref), 1))], axis=1)
    dt = tau / 2000
    prony = Prony(g, tau, dt, mem.elastic_stress(*mem.deformation(ref)), relaxed=False)
    stretched = ref * np.array([1.3, 1.0 / 1.1, 1.0])
    s_e = mem.elastic_stress(*mem.deformation(stretched))
    s0 = prony.step(s_e)[:, 0]
    t = np.arange(1, 6001) * dt
    ratio = np.array([prony.step(s_e)[:, 0] for _ in t]) / s0
    expect = 1 - g * (1 - np.exp(-t / tau))
    assert np.abs(ratio - expect[:, None]).max() < 1e-3 * g


def test_prony_relaxed_prestretch_is_steady():
    prony = Prony(0.2, 0.1, 1e-4, np.array([5.0, 5.0, 0.0]), relaxed=True)
    assert np.allclose(prony.stress(), [4.0, 4.0, 0.0])
    for _ in range(100):
        s = prony.step(np.array([5.0, 5.0, 0.0]))
    assert np.allclose(s, [4.0, 4.0, 0.0])


def test_free_fall_is_ballistic():
    mem, x0, free = _sheet(4, 2e6, 0.2e-3)
    h, n = 1e-4, 500
    c0, v0 = np.array([0.01, -0.02, 0.5]), np.array([0.3, 0.0, 1.0])
    ball = Ball(c0.copy(), v0.copy(), 0.05, 0.01)
    prony = Prony(0.1, 0.1, h, mem.elastic_stress(*mem.deformation(x0)))
    tr = integrate(mem, prony, x0, np.zeros_like(x0), free, h, np.arange(0, n + 1, 50), ball)
    t = np.arange(0, n + 1, 50)[:, None] * h
    g = np.array([0.0, 0.0, -GRAVITY])
    assert np.allclose(tr["centre"], c0 + v0 * t + 0.5 * g * t**2, rtol=0, atol=1e-12)
    assert np.allclose(tr["velocity"], v0 + g * t, rtol=0, atol=1e-12)
    assert np.allclose(tr["x"][-1], x0, rtol=0, atol=1e-12)  # the sheet stays at rest


def test_sphere_contact_conserves_momentum_and_removes_penetration():
    mem, x0, free = _sheet(8, 2e6, 0.2e-3)
    rng = np.random.default_rng(1)
    x = x0 + 1e-4 * rng.standard_normal(x0.shape) * free[:, None]
    v = 0.1 * rng.standard_normal(x0.shape) * free[:, None]
    inv_mass = np.where(free, 1.0 / mem.mass, 0.0)
    radius = 0.02
    centre, velocity = np.array([0.003, -0.004, radius - 0.004]), np.array([0.0, 0.0, -2.0])
    m_ball = 0.03
    p0 = (mem.mass[:, None] * v).sum(0) + m_ball * velocity
    c, vel, n = sphere_contact(
        x, v, inv_mass, mem.cells, centre, velocity, m_ball, radius, 1e-4, 0.7, reach=0.05
    )
    assert n > 0 and c[2] > centre[2]
    p1 = (mem.mass[:, None] * v).sum(0) + m_ball * vel
    assert np.allclose(p0, p1, rtol=0, atol=1e-12)
    q, _ = closest_points(x[mem.cells], c)
    gap = np.linalg.norm(q - c, axis=1).min()
    assert gap > radius * (1 - 1e-3)


@pytest.fixture(scope="module")
def drops():
    """Full-resolution drops: a small dense ball on a soft thin sheet (deep, narrow dent) and
    a large light ball on a stiff thick sheet."""
    rng = np.random.default_rng(5)
    return [
        simulate_trampoline(
            1.2e6, 0.16e-3, 0.2, 0.05, 0.015, 0.0135, rng, drop=(0.03, -0.02, 0.27)
        ),
        simulate_trampoline(4.5e6, 0.38e-3, 0.05, 3.0, 0.055, 0.04, rng),
    ]


def _assert_no_penetration(out: dict) -> None:
    r = 0.5 * np.ptp(out["mesh_pos"][0, out["n_sheet"] :, 2])  # ball radius (icosphere poles)
    assert r > 0
    pen = out["diagnostics"]["max_penetration"]
    assert pen < 2e-3 * r, (pen, r)
    # every sheet node outside the sphere at every stored frame
    sheet = out["mesh_pos"][:, : out["n_sheet"]].astype(np.float64)
    d = np.linalg.norm(sheet - out["ball_centre"][:, None], axis=2).min(1)
    assert d.min() > r * (1 - 2e-3)
    # the ball really hit and dented the sheet, then came back up
    assert sheet[:, :, 2].min() < -0.01
    assert out["ball_centre"][-1, 2] > out["ball_centre"][:, 2].min() + 0.01


def test_no_penetration(drops):
    for out in drops:
        _assert_no_penetration(out)


def test_small_preset_sheet_holds_its_smallest_ball():
    """The `small` preset's coarse sheet: node spacing below its smallest ball's radius, and
    the drops of the full-resolution test (smallest dense ball, largest light ball) neither
    penetrate nor pass a node into the ball."""
    opts = Trampoline.presets["small"].options
    n, d_min = int(opts["n_grid"]), float(opts["min_diameter"])
    assert STRETCH * SIZE_REF / n / np.sqrt(2) < d_min / 2
    rng = np.random.default_rng(5)
    for young, thick, g, tau, diameter, mass, drop in (
        (1.2e6, 0.16e-3, 0.2, 0.05, d_min, 0.11, (0.03, -0.02, 0.27)),
        (4.5e6, 0.38e-3, 0.05, 3.0, 0.055, 0.04, None),
    ):
        out = simulate_trampoline(
            young, thick, g, tau, diameter, mass, rng, n_grid=n,
            ball_subdivisions=int(opts["ball_subdivisions"]), drop=drop,
        )  # fmt: skip
        assert out["n_sheet"] == (n + 1) ** 2 + n**2
        _assert_no_penetration(out)


def test_rebound_flight_is_ballistic(drops):
    out = drops[0]  # the light ball leaves the sheet and flies freely
    c = out["ball_centre"]
    sheet = out["mesh_pos"][:, : out["n_sheet"]].astype(np.float64)
    r = 0.0075
    gap = np.linalg.norm(sheet - c[:, None], axis=2).min(1) - r
    free_frames = np.flatnonzero(gap > 2e-3)
    free_frames = free_frames[free_frames > LEAD_FRAMES + 2]
    run = free_frames[np.flatnonzero(np.diff(free_frames) == 1)]
    assert len(run) >= 3
    acc = (c[run + 1, 2] - 2 * c[run, 2] + c[run - 1, 2])[1:-1] / FRAME_DT**2
    assert np.allclose(acc, -GRAVITY, rtol=1e-6)


def test_energy_bound_without_gravity_and_friction():
    mem, x0, free = _sheet(12, 3e6, 0.3e-3)
    h = 0.9 * 2.0 / max_frequency(mem, x0, free)
    prony = Prony(0.0, 1.0, h, mem.elastic_stress(*mem.deformation(x0)), relaxed=False)
    m, v0, r = 0.05, 1.5, 0.015
    ball = Ball(np.array([0.01, 0.02, r + 1e-4]), np.array([0.0, 0.0, -v0]), m, r, friction=0.0)
    e0 = 0.5 * m * v0**2 + mem.energy(x0)
    rec = np.arange(0, int(0.1 / h), 5)
    tr = integrate(mem, prony, x0, np.zeros_like(x0), free, h, rec, ball, 0.0, energies=True)
    e = tr["kinetic"] + tr["strain"] + 0.5 * m * (tr["velocity"] ** 2).sum(1)
    assert e.max() < 1.01 * e0  # no energy gained
    assert abs(e[-1] / e0 - 1) < 5e-3  # after the bounce: little lost in the hard contact
    assert tr["centre"][-1, 2] > r  # it did bounce back


def test_rigid_ball_and_record_layout():
    sc = Trampoline()
    preset = sc.preset("tiny")
    rng = np.random.default_rng(2)
    params = sc.sample_params(rng, "train", preset)
    rec = sc.generate_trajectory(params, rng, preset)
    T, n_sheet = preset.options["n_frames"], 81 + 64
    pos, cells, nt = rec["mesh_pos"], rec["cells"], rec["node_type"]
    assert pos.dtype == np.float32 and pos.shape == (T, n_sheet + 42, 3)
    assert cells.dtype == np.int32 and cells.shape == (4 * 64 + 80, 3)
    assert cells[:256].max() < n_sheet and cells[256:].min() >= n_sheet
    assert nt.dtype == np.int8 and np.all(nt[n_sheet:] == 3)
    assert np.count_nonzero(nt == 1) == 4 * 8 and set(np.unique(nt[:n_sheet])) == {0, 1}
    assert "node_load" not in rec
    # frame 0: flat pre-stretched sheet at rest, ball above it
    assert np.allclose(pos[0, :n_sheet, 2], 0) and np.isclose(np.ptp(pos[0, :n_sheet, 0]), SIZE)
    assert pos[0, n_sheet:, 2].min() > 0
    # clamped nodes never move; ball nodes move as one translating body
    clamped = nt == 1
    assert np.array_equal(pos[:, clamped], np.broadcast_to(pos[0, clamped], pos[:, clamped].shape))
    ball = pos[:, n_sheet:].astype(np.float64)
    rel = ball - ball.mean(1, keepdims=True)
    assert np.allclose(rel, rel[0], atol=1e-6)
    # sensing: both labels, every 2nd frame, SDF negative under the sheet
    assert rec["pc_pos"].shape == (5, 64, 3) and np.array_equal(rec["pc_frames"], [0, 2, 4, 6, 8])
    assert set(np.unique(rec["pc_type"])) == {0, 1}
    q, s = rec["sdf_query"][0], rec["sdf_value"][0]
    inside = (np.abs(q[:, :2]).max(1) < 0.12) & (np.abs(q[:, 2]) > 0.005)
    assert np.array_equal(s[inside] < 0, q[inside, 2] < 0)


def test_params_respect_ranges_and_density_bounds():
    sc = Trampoline()
    preset = sc.preset("small")
    rng = np.random.default_rng(0)
    p = np.stack([sc.sample_params(rng, "train", preset) for _ in range(400)])
    for k, name in enumerate(sc.param_names):
        lo, hi = sc.param_ranges[name]
        assert p[:, k].min() >= lo and p[:, k].max() <= hi, name
    d_min = Trampoline.presets["small"].options["min_diameter"]
    assert set(np.round(p[:, 4], 3)) == {d for d in DIAMETERS if d >= d_min - 1e-12}
    rho = p[:, 5] / (np.pi / 6 * p[:, 4] ** 3)
    assert rho.min() >= 268 * (1 - 1e-9) and rho.max() <= 7850 * (1 + 1e-9)
    # tau log-uniform: about half the draws below the geometric mean of the range
    assert 0.4 < np.mean(p[:, 3] < 10**-0.5) < 0.6
    assert mass_bounds(0.015) == (0.009, pytest.approx(7850 * np.pi / 6 * 0.015**3))
    tiny = np.stack([sc.sample_params(rng, "train", sc.preset("tiny")) for _ in range(50)])
    assert tiny[:, 4].min() >= 0.04


def test_same_seed_gives_identical_output():
    sc = Trampoline()
    preset = sc.preset("tiny")
    a = sc.generate_trajectory(
        sc.sample_params(np.random.default_rng(3), "t", preset), np.random.default_rng(4), preset
    )
    b = sc.generate_trajectory(
        sc.sample_params(np.random.default_rng(3), "t", preset), np.random.default_rng(4), preset
    )
    for k in a:
        assert np.array_equal(a[k], b[k]), k


def test_tiny_preset_end_to_end(tmp_path):
    run_cli(
        "peach-data",
        "scene=trampoline",
        "preset=tiny",
        f"data_dir={tmp_path}",
        "jobs=1",
        "progress=false",
    )
    with h5py.File(tmp_path / "trampoline" / "tiny" / "train.h5") as f:
        assert f.attrs["dim"] == 3 and f.attrs["scene"] == "trampoline"
        assert list(f.attrs["param_names"]) == list(Trampoline.param_names)
        g = f["task_00000/traj_00"]
        assert g["mesh_pos"].shape[2] == 3 and 3 in g["node_type"][()]


@pytest.mark.parametrize(
    "options,match",
    [({"n_grid": 1}, "n_grid"), ({"n_frames": 2}, "n_frames"), ({"colour": 1}, "unknown")],
)
def test_bad_options_are_named(options, match):
    from peach.interfaces import ScenePreset

    preset = ScenePreset(tasks={"train": 1}, trajectories_per_task=1, options=options)
    params = Trampoline().sample_params(
        np.random.default_rng(0), "train", Trampoline.presets["tiny"]
    )
    with pytest.raises(ValueError, match=match):
        Trampoline().generate_trajectory(params, np.random.default_rng(0), preset)
