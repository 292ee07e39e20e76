"""Sheet Deformation physics against independent references: Kirchhoff plate theory, the
membrane limit, symmetry, rigid-motion invariance; the generated record and the CLI."""

from __future__ import annotations

import h5py
import numpy as np
import pytest
from conftest import run_cli

from peach.data.format import TRAJ_FIELDS, check_file, check_trajectory
from peach.fem.bending import (
    clamped_bending_matrix,
    cotan_laplacian,
    mixed_voronoi_areas,
    plate_rigidity,
)
from peach.fem.membrane3d import SVKMembrane
from peach.fem.sheet import SheetProblem, square_sheet
from peach.sensing import signed_distance_3d
from peach_plugins.scenes.sheet_deformation import SheetDeformation
from peach_plugins.scenes.sheet_deformation.physics import (
    FORCE,
    SIDE,
    THICKNESS,
    simulate_sheet,
)

E10, NU = 10.0e6, 0.3
ALPHA_CLAMPED = 0.0056  # clamped square, central point load: w = alpha P a^2 / D (Timoshenko)


def rotation(axis, angle) -> np.ndarray:
    k = np.asarray(axis, float) / np.linalg.norm(axis)
    kx = np.array([[0, -k[2], k[1]], [k[2], 0, -k[0]], [-k[1], k[0], 0]])
    return np.eye(3) + np.sin(angle) * kx + (1 - np.cos(angle)) * kx @ kx


def centre_deflection(n: int, load: float, young: float = E10) -> float:
    sheet = square_sheet(n, SIDE)
    problem = SheetProblem(sheet, young, NU, THICKNESS)
    c = (n * n) // 2
    loads = np.zeros((2, n * n, 3))
    loads[1, c, 2] = load
    return float(problem.quasi_static(loads)["positions"][1, c, 2])


# ---------------------------------------------------------------- element kernels


@pytest.fixture(scope="module")
def membrane():
    sheet = square_sheet(5, SIDE)
    rng = np.random.default_rng(0)
    d = 2e-3 * rng.standard_normal(sheet.nodes.shape)
    return SVKMembrane(sheet.nodes, sheet.cells, E10, NU, THICKNESS), sheet, d


def test_membrane_gradient_hessian_finite_differences(membrane):
    mem, sheet, d = membrane
    f, k = mem.gradient_hessian(d)
    rng = np.random.default_rng(1)
    v = rng.standard_normal(d.shape)
    eps = 1e-7
    fd = (mem.energy(d + eps * v).sum() - mem.energy(d - eps * v).sum()) / (2 * eps)
    dofs = (3 * sheet.cells[:, :, None] + np.arange(3)).reshape(-1, 9)
    np.testing.assert_allclose(fd, (f * v.ravel()[dofs]).sum(), rtol=1e-6)
    f_plus, _ = mem.gradient_hessian(d + eps * v)
    f_minus, _ = mem.gradient_hessian(d - eps * v)
    kv = np.einsum("fpq,fq->fp", k, v.ravel()[dofs])
    np.testing.assert_allclose(
        (f_plus - f_minus) / (2 * eps), kv, rtol=1e-5, atol=1e-6 * np.abs(kv).max()
    )


def test_membrane_uniform_stretch_is_plane_stress(membrane):
    mem, sheet, _ = membrane
    eps = 0.01  # stretch along a rotated in-plane axis, then rotate the whole sheet
    r = rotation([0.3, -1.0, 0.4], 0.9)
    axis = np.array([np.cos(0.4), np.sin(0.4), 0.0])
    x = sheet.nodes + eps * (sheet.nodes @ axis)[:, None] * axis
    w = mem.energy(x @ r.T - sheet.nodes).sum()
    green = eps + 0.5 * eps**2
    expect = 0.5 * E10 / (1 - NU**2) * green**2 * THICKNESS * SIDE**2
    np.testing.assert_allclose(w, expect, rtol=1e-10)


def test_rigid_motion_invariance(membrane):
    mem, sheet, d = membrane
    r, shift = rotation([1.0, 2.0, -0.5], 1.1), np.array([0.3, -0.1, 0.2])
    x = sheet.nodes + d
    d_rot = x @ r.T + shift - sheet.nodes
    np.testing.assert_allclose(mem.energy(d_rot), mem.energy(d), rtol=1e-9, atol=1e-18)
    f, k = mem.gradient_hessian(d)
    f_rot, k_rot = mem.gradient_hessian(d_rot)
    big = np.kron(np.eye(3), r)  # rotates each of the 3 nodes' vectors
    np.testing.assert_allclose(f_rot, f @ big.T, atol=1e-9 * np.abs(f).max())
    np.testing.assert_allclose(k_rot, big @ k @ big.T, atol=1e-9 * np.abs(k).max())
    assert np.allclose(mem.energy(np.zeros_like(d) + shift), 0.0, atol=1e-20)
    # bending of a free (unclamped) sheet: sum_i |L x|^2 / A_i is invariant as L 1 = 0
    big_sheet = square_sheet(7, SIDE)
    lap = cotan_laplacian(big_sheet.nodes, big_sheet.cells)
    area = mixed_voronoi_areas(big_sheet.nodes, big_sheet.cells)
    xb = big_sheet.nodes.copy()
    xb[:, 2] = 0.01 * np.sin(20 * xb[:, 0]) * np.cos(15 * xb[:, 1])
    e0 = (((lap @ xb) ** 2).sum(1) / area).sum()
    e1 = (((lap @ (xb @ r.T + shift)) ** 2).sum(1) / area).sum()
    np.testing.assert_allclose(e1, e0, rtol=1e-10)


def test_bending_operator_on_a_grid():
    sheet = square_sheet(5, 4.0)  # spacing 1
    lap = cotan_laplacian(sheet.nodes, sheet.cells).toarray()
    c = 12  # centre node: the 5-point stencil (diagonal edges have zero cotan weight)
    row = np.zeros(25)
    row[[7, 11, 13, 17]], row[c] = 1.0, -4.0
    np.testing.assert_allclose(lap[c], row, atol=1e-12)
    a = mixed_voronoi_areas(sheet.nodes, sheet.cells)
    np.testing.assert_allclose(a.sum(), 16.0)
    np.testing.assert_allclose(a[~sheet.edge], 1.0)
    # a bowl w = (1 - x^2)(1 - y^2) has Laplacian -2 (2 - x^2 - y^2), matched (exactly, as
    # the 5-point stencil is exact for it) at the interior nodes
    x, y = sheet.nodes[:, 0], sheet.nodes[:, 1]
    w = (1 - x**2) * (1 - y**2)
    np.testing.assert_allclose(
        (lap @ w / a)[~sheet.edge], (-2 * (2 - x**2 - y**2))[~sheet.edge], atol=1e-12
    )
    # clamped operator: symmetric positive definite on the free nodes
    q = clamped_bending_matrix(
        sheet.ext_nodes, sheet.ext_cells, sheet.ext_to_node, sheet.domain_cells, 25, 1.0
    )
    qf = q.toarray()[np.ix_(~sheet.edge, ~sheet.edge)]
    np.testing.assert_allclose(qf, qf.T, atol=1e-12)
    assert np.linalg.eigvalsh(qf).min() > 0


# ---------------------------------------------------------------- plate references


def test_central_point_load_matches_kirchhoff():
    """Small load (linear regime): w = alpha P a^2 / D; converges as the mesh is refined."""
    d = plate_rigidity(E10, NU, THICKNESS)
    ratios = [centre_deflection(n, 1e-3) / (ALPHA_CLAMPED * 1e-3 * SIDE**2 / d) for n in (15, 29)]
    assert 1.0 < ratios[0] < 1.08, ratios  # 1.065 at the scene's 15 x 15 nodes
    assert 1.0 < ratios[1] < 1.03, ratios  # 1.021 (and 1.008 at 57 x 57)
    assert ratios[1] < ratios[0]
    # linear regime: the deflection scales with E^-1
    np.testing.assert_allclose(
        centre_deflection(15, 1e-3, 5 * E10) * 5, centre_deflection(15, 1e-3, E10), rtol=1e-4
    )


def test_large_load_slope_tends_to_membrane_limit():
    """log w vs log P: slope 1 for small loads, falling towards the membrane limit 1/3."""
    n = 15
    sheet = square_sheet(n, SIDE)
    problem = SheetProblem(sheet, E10, NU, THICKNESS)
    c = (n * n) // 2
    p = np.concatenate([[0.0], np.geomspace(0.01, 1000.0, 31)])  # N, geometric load path
    loads = np.zeros((len(p), n * n, 3))
    loads[:, c, 2] = p
    w = problem.quasi_static(loads)["positions"][1:, c, 2]
    slope = np.diff(np.log(w)) / np.diff(np.log(p[1:]))
    assert slope[0] > 0.97  # plate bending
    assert np.all(np.diff(slope) < 1e-3)  # monotone stiffening
    assert 1 / 3 < slope[-1] < 0.345, slope[-1]  # 30 t deflection: nearly the membrane limit


def test_mirror_symmetry():
    n = 15
    sheet = square_sheet(n, SIDE)
    problem = SheetProblem(sheet, 30e6, NU, THICKNESS)
    mirror = (np.arange(n * n) // n) * n + (n - 1 - np.arange(n * n) % n)  # x -> -x
    np.testing.assert_allclose(sheet.nodes[mirror] * [-1, 1, 1], sheet.nodes, atol=1e-15)
    loads = np.zeros((4, n * n, 3))
    loads[:, [40, 41, 150], 2] = np.linspace(0, 1, 4)[:, None] * [8.0, 8.0, -15.0]
    x = problem.quasi_static(loads)["positions"]
    xm = problem.quasi_static(loads[:, mirror])["positions"]
    np.testing.assert_allclose(xm[:, mirror] * [-1, 1, 1], x, atol=1e-9 * np.abs(x[..., 2]).max())
    # a load symmetric about x = 0 gives a symmetric shape
    sym = np.zeros((2, n * n, 3))
    sym[1, [110, 114], 2] = 10.0
    xs = problem.quasi_static(sym)["positions"][1]
    np.testing.assert_allclose(xs[mirror] * [-1, 1, 1], xs, atol=1e-12)


# ---------------------------------------------------------------- generated data


@pytest.fixture(scope="module")
def full_run():
    return simulate_sheet(E10, np.random.default_rng(3))


def test_trajectory_physics(full_run):
    out = full_run
    pos, load, nt = out["mesh_pos"], out["node_load"], out["node_type"]
    assert pos.shape == (50, 225, 3) and out["cells"].shape == (392, 3)
    assert np.count_nonzero(nt == 1) == 56 and np.abs(pos[:, nt == 1] - pos[0, nt == 1]).max() == 0
    # frame 0 unloaded and flat; linear ramp to two 20 N forces off the clamped edge
    assert not load[0].any() and not pos[0, :, 2].any()
    np.testing.assert_allclose(load, np.linspace(0, 1, 50)[:, None, None] * load[-1], atol=1e-6)
    assert not load[..., :2].any() and not load[:, nt == 1].any()
    np.testing.assert_allclose(np.abs(load[-1, :, 2]).sum(), 2 * FORCE, rtol=1e-6)
    # the settled force magnitude: max |w| of a few thicknesses at E = 10 MPa
    assert 3 * THICKNESS < out["diagnostics"]["max_abs_w"] < 10 * THICKNESS
    assert out["diagnostics"]["newton_iterations"] <= 4 * 49


def test_record_layout_and_determinism():
    scene = SheetDeformation()
    preset = scene.preset("tiny")
    params = scene.sample_params(np.random.default_rng(0), "train", preset)
    assert 10e6 <= params[0] <= 500e6 and scene.log_params == ("youngs_modulus",)
    rec = scene.generate_trajectory(params, np.random.default_rng(5), preset)
    again = scene.generate_trajectory(params, np.random.default_rng(5), preset)
    for k in rec:
        np.testing.assert_array_equal(rec[k], again[k])
    check_trajectory(rec, 3, "tiny record")
    t, n = 8, 49
    assert rec["mesh_pos"].shape == (t, n, 3) and rec["node_load"].shape == (t, n, 3)
    assert rec["pc_pos"].shape == (4, 64, 3) and not rec["pc_type"].any()
    assert rec["pc_frames"].tolist() == [0, 2, 4, 6]
    # observed points lie on the sheet; SDF values are signed distances to it (+ above)
    for k, f in enumerate(rec["pc_frames"]):
        x = rec["mesh_pos"][f].astype(np.float64)
        assert np.abs(signed_distance_3d(rec["pc_pos"][k], x, rec["cells"])).max() < 1e-6
        np.testing.assert_allclose(
            rec["sdf_value"][k], signed_distance_3d(rec["sdf_query"][k], x, rec["cells"]), atol=1e-7
        )
    q0 = rec["sdf_query"][0].astype(np.float64)  # frame 0: flat sheet at z = 0
    inside = (np.abs(q0[:, :2]) < 0.069).all(1)
    np.testing.assert_allclose(rec["sdf_value"][0][inside], q0[inside, 2], atol=1e-7)


def test_cli_generates_tiny_preset(tmp_path):
    run_cli(
        "peach-data", "scene=sheet_deformation", "preset=tiny", f"data_dir={tmp_path}",
        "jobs=1", "progress=false",
    )  # fmt: skip
    for split, n_tasks in (("train", 3), ("val", 2), ("test", 2)):
        path = tmp_path / "sheet_deformation" / "tiny" / f"{split}.h5"
        attrs = check_file(path, scene="sheet_deformation", dim=3)
        assert list(np.asarray(attrs["param_names"]).astype(str)) == ["youngs_modulus"]
        with h5py.File(path, "r") as f:
            assert len(f) == n_tasks
            for t in f:
                for j in f[t]:
                    rec = {k: f[t][j][k][()] for k in f[t][j]}
                    assert set(TRAJ_FIELDS) | {"node_load"} == set(rec)
                    check_trajectory(rec, 3, f"{path}/{t}/{j}")
    # the docs picture of a 3D dataset
    from peach.report.plot_sample import plot_trajectory

    png = plot_trajectory(tmp_path / "sheet_deformation" / "tiny" / "train.h5", tmp_path / "s.png")
    assert png.stat().st_size > 10_000
