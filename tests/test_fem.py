"""Tests of the 2D finite-element core (peach.fem)."""

from __future__ import annotations

import numpy as np
import pytest
import scipy.sparse.linalg as spla

from peach.fem import (
    Assembler,
    BandedCholesky,
    CircleContact,
    IndentationProblem,
    NeoHookean,
    boundary_edges,
    disk_mesh,
    newton,
    point_in_polygon,
    segment_distance,
    shape_gradients,
    trapezoid_mesh,
)

E_TEST = 1.0e6


def _mesh():
    return trapezoid_mesh(9, 9, bottom_width=1.0, top_width=0.8, height=1.0, top_shift=0.1)


def test_trapezoid_mesh_and_boundary():
    nodes, cells = _mesh()
    assert nodes.shape == (81, 2) and cells.shape == (128, 3)
    assert np.all(shape_gradients(nodes, cells)[1] > 0)  # counter-clockwise
    edges = boundary_edges(cells)
    assert edges.shape == (32, 2)
    # outward normal to the right of a -> b: points away from the (convex) block's centroid
    d = nodes[edges[:, 1]] - nodes[edges[:, 0]]
    normal = np.stack([d[:, 1], -d[:, 0]], axis=1)
    mid = nodes[edges].mean(axis=1) - nodes.mean(axis=0)
    assert np.all(np.einsum("ei,ei->e", normal, mid) > 0)
    disk, dcells = disk_mesh((0.5, 2.0), 0.3, 16)
    assert disk.shape == (17, 2) and np.all(shape_gradients(disk, dcells)[1] > 0)
    assert np.allclose(np.linalg.norm(disk[1:] - disk[0], axis=1), 0.3)


def test_geometry_helpers():
    nodes, cells = _mesh()
    edges = boundary_edges(cells)
    assert point_in_polygon(np.array([0.0, 0.5]), nodes, edges)
    assert not point_in_polygon(np.array([0.0, 1.2]), nodes, edges)
    assert not point_in_polygon(np.array([0.9, 0.9]), nodes, edges)
    dist = segment_distance(nodes, edges, np.array([0.1, 1.3]))
    assert np.isclose(dist.min(), 0.3)


@pytest.mark.parametrize("nu", [-0.9, 0.3, 0.49])
def test_neohookean_gradient_hessian_finite_differences(nu):
    nodes, cells = _mesh()
    rng = np.random.default_rng(1)
    mat = NeoHookean(nodes, cells, E_TEST, nu)
    x = nodes @ np.array([[0.1, 0.1], [-0.2, -0.1]]) + 0.02 * rng.standard_normal(nodes.shape)
    grad, hess = mat.gradient_hessian(x)  # x: a finite displacement field
    v = rng.standard_normal(x.shape)
    ve = v[cells].reshape(-1, 6)
    eps = 1e-6
    de = (mat.energy(x + eps * v) - mat.energy(x - eps * v)) / (2 * eps)
    assert np.allclose(de, np.einsum("fi,fi->f", grad, ve), rtol=1e-6, atol=1e-6 * np.abs(de).max())
    dg = (mat.gradient_hessian(x + eps * v)[0] - mat.gradient_hessian(x - eps * v)[0]) / (2 * eps)
    hv = np.einsum("fij,fj->fi", hess, ve)
    assert np.allclose(dg, hv, rtol=1e-5, atol=1e-6 * np.abs(hv).max())
    assert np.allclose(hess, hess.transpose(0, 2, 1))


def test_neohookean_rejects_inverted_elements():
    nodes, cells = _mesh()
    mat = NeoHookean(nodes, cells, E_TEST, 0.3)
    u = np.zeros_like(nodes)
    u[40] = nodes[41] - nodes[40] + 0.2  # push an interior node through its neighbours
    assert np.isinf(mat.energy(u)).any()
    assert np.all(mat.energy(np.zeros_like(nodes)) == 0)


def test_contact_gradient_hessian_finite_differences():
    nodes, cells = _mesh()
    edges = boundary_edges(cells)
    radius = 0.15
    center = np.array([0.07, 1.0 + radius - 0.01])  # presses into two top edges
    contact = CircleContact(nodes, edges, radius, stiffness=1e4 * E_TEST / 0.125, n_sub=3)
    rng = np.random.default_rng(2)
    x = nodes + 1e-3 * rng.standard_normal(nodes.shape)
    grad, hess, g_center = contact.gradient_hessian(x, center)
    assert np.count_nonzero(np.abs(grad).sum(axis=1)) >= 2
    asm = Assembler(len(nodes), cells)
    vidx, midx = asm.vector_index(edges), asm.matrix_index(edges)
    g = asm.vector(vidx, grad)
    K = asm.csr(asm.matrix_data([(midx, hess)]))
    eps = 1e-7
    for _ in range(3):
        v = rng.standard_normal(x.shape)
        de = (contact.energy(x + eps * v, center) - contact.energy(x - eps * v, center)) / (2 * eps)
        assert np.isclose(de, g @ v.ravel(), rtol=1e-6)
        gp = asm.vector(vidx, contact.gradient_hessian(x + eps * v, center)[0])
        gm = asm.vector(vidx, contact.gradient_hessian(x - eps * v, center)[0])
        kv = K @ v.ravel()
        assert np.allclose((gp - gm) / (2 * eps), kv, rtol=1e-5, atol=1e-5 * np.abs(kv).max())
    for i in range(2):
        dc = np.eye(2)[i] * eps
        de = (contact.energy(x, center + dc) - contact.energy(x, center - dc)) / (2 * eps)
        assert np.isclose(de, g_center[i], rtol=1e-6)
    assert np.allclose(g_center, -g.reshape(-1, 2).sum(axis=0))  # action = reaction


@pytest.mark.parametrize("nu", [-0.9, 0.3, 0.49])
def test_tangent_at_rest_equals_scikit_fem_plane_stress(nu):
    skfem = pytest.importorskip("skfem")
    from skfem.models.elasticity import lame_parameters, linear_elasticity

    nodes, cells = _mesh()
    mat = NeoHookean(nodes, cells, E_TEST, nu)
    asm = Assembler(len(nodes), cells)
    zero = np.zeros_like(nodes)
    K = asm.csr(asm.matrix_data([(asm.matrix_index(cells), mat.gradient_hessian(zero)[1])]))

    # scikit-fem's Lame parameters are the 3D (plane-strain) ones; plane stress replaces
    # lambda by 2 mu lambda / (lambda + 2 mu) = E nu / (1 - nu^2)
    lam, mu = lame_parameters(E_TEST, nu)
    lam_ps = 2 * mu * lam / (lam + 2 * mu)
    assert np.isclose(lam_ps, E_TEST * nu / (1 - nu**2))
    basis = skfem.Basis(
        skfem.MeshTri(nodes.T.copy(), cells.T.copy()), skfem.ElementVector(skfem.ElementTriP1())
    )
    K_ref = skfem.asm(linear_elasticity(lam_ps, mu), basis).tocsr()
    order = basis.nodal_dofs.T.ravel()  # our DOF 2n + i is scikit-fem's nodal_dofs[i, n]
    K_ref = K_ref[order][:, order]
    diff = abs(K - K_ref).max()
    assert diff <= 1e-10 * abs(K_ref).max()


def test_banded_cholesky_matches_spsolve():
    nodes, cells = _mesh()
    free = np.repeat(nodes[:, 1] > 0, 2)
    asm = Assembler(len(nodes), cells, free)
    mat = NeoHookean(nodes, cells, E_TEST, 0.2)
    hess = mat.gradient_hessian(np.zeros_like(nodes))[1]
    data = asm.matrix_data([(asm.matrix_index(cells), hess)])
    rhs = np.random.default_rng(3).standard_normal(asm.n_free)
    chol = BandedCholesky(asm.indptr, asm.indices, asm.n_free)
    assert chol.bandwidth < 40  # RCM keeps the band narrow on a 9 x 9 grid
    ref = spla.spsolve(asm.csr(data).tocsc(), rhs)
    assert np.allclose(chol.solve(data, rhs), ref, rtol=1e-9, atol=1e-12 * np.abs(ref).max())


@pytest.mark.parametrize("nu", [0.3, -0.5, 0.45])
def test_uniaxial_compression_lateral_strain(nu):
    """Frictionless rollers top and bottom: homogeneous uniaxial stress, e_lat = -nu e_ax."""
    height, width, strain = 1.0, 0.6, -1e-4
    nodes, cells = trapezoid_mesh(7, 7, width, width, height, 0.0)
    bottom, top = np.isclose(nodes[:, 1], 0), np.isclose(nodes[:, 1], height)
    fixed = np.zeros((len(nodes), 2), bool)
    fixed[bottom | top, 1] = True
    fixed[np.argmin(nodes[:, 0] + nodes[:, 1]), 0] = True  # bottom-left corner: no rigid slide
    u_fixed = np.zeros((len(nodes), 2))
    u_fixed[top, 1] = strain * height
    mat = NeoHookean(nodes, cells, E_TEST, nu)
    asm = Assembler(len(nodes), cells, ~fixed.ravel())
    vidx, midx = asm.vector_index(cells), asm.matrix_index(cells)
    full = Assembler(len(nodes), cells)
    full_vidx = full.vector_index(cells)

    def disp(u):
        return asm.expand(u, u_fixed.ravel()).reshape(-1, 2)

    def grad_hess(u):
        g, h = mat.gradient_hessian(disp(u))
        scale = np.linalg.norm(full.vector(full_vidx, g))  # includes the reactions
        return asm.vector(vidx, g), asm.matrix_data([(midx, h)]), scale

    res = newton(
        lambda u: float(mat.energy(disp(u)).sum()),
        grad_hess,
        BandedCholesky(asm.indptr, asm.indices, asm.n_free),
        np.zeros(asm.n_free),
        rtol=1e-10,
    )
    assert res.converged and res.iterations <= 5
    x = nodes + disp(res.u)
    right, left = np.isclose(nodes[:, 0], width / 2), np.isclose(nodes[:, 0], -width / 2)
    lateral = (x[right, 0] - x[left, 0]) / width - 1
    assert np.allclose(lateral, -nu * strain, rtol=2e-3, atol=0)


def test_indentation_rejects_tunnelling_states():
    nodes, cells = _mesh()
    prob = IndentationProblem(nodes, cells, np.isclose(nodes[:, 1], 0), E_TEST, 0.3, radius=0.2)
    u = np.zeros(prob.asm.n_free)
    assert prob.energy(u, np.array([0.0, 1.25])) == 0.0  # no contact
    assert np.isfinite(prob.energy(u, np.array([0.0, 1.17])))  # shallow penetration
    assert np.isinf(prob.energy(u, np.array([0.0, 1.12])))  # penetration > radius / 4
    assert np.isinf(prob.energy(u, np.array([0.0, 0.9])))  # centre inside the block
