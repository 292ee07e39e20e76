"""Bending Beam physics: a cantilever under a smooth end load, Kelvin-Voigt, large deflection.

Settled modelling choices (dimensionless, consistent units: length, force and time units
such that E ~ 1; plane stress, per unit thickness):

* Beam: rectangle ``[0, L] x [-H/2, H/2]``, L ~ N(10, 1), H ~ N(0.3, 0.01), target element
  size h ~ N(0.2, 0.02) per trajectory (clipped to [5, 15], [0.2, 0.4], [0.1, 0.3]); a
  structured grid of ``round(L / h)`` x ``max(2, round(H / h))`` quads split along
  alternating diagonals.  Left edge clamped (node_type 1).
* Elements: the P1 triangles are lifted to P2 (6-node) for the simulation, because P1 at two
  elements through the height locks in bending (44 % too stiff); only the P1 vertices and
  triangles are stored.  3-point quadrature (QUAD_DEGREE).
* Material: St Venant-Kirchhoff, plane stress, geometric nonlinearity, with Kelvin-Voigt
  viscosity ``S_v = tau C : dE/dt`` (:mod:`peach.fem.viscoelastic`).
* Load: a dead end load ``(Fx, Fy)`` (total force), Fx ~ U[-1e-7, 1e-7], Fy ~ U[-3e-5, 3e-5],
  spread as a uniform traction ``F / H`` over the right edge (consistent nodal forces).  Its
  history is the clamped cubic spline through (0, 0), (T_PEAK, 1), (T_ZERO, 0) (zero slope at
  the three knots, i.e. 3 s^2 - 2 s^3 up and down), then zero until DURATION: the beam creeps
  back during the last 0.5 time units, 1 to 10 relaxation times.
* Time: quasi-static, 100 stored frames over DURATION = 2.5 time units, 4 BDF2 steps per frame.
"""

from __future__ import annotations

import numpy as np

from peach.fem import (
    KelvinVoigtP2,
    boundary_edges,
    edge_load_p1,
    edge_load_p2,
    p2_boundary_edges,
    p2_mesh,
    trapezoid_mesh,
)

LENGTH = (10.0, 1.0)  # mean, std
HEIGHT = (0.3, 0.01)
MESH_SIZE = (0.2, 0.02)
CLIP = {"length": (5.0, 15.0), "height": (0.2, 0.4), "mesh_size": (0.1, 0.3)}
FORCE_X = 1.0e-7  # |Fx| bound
FORCE_Y = 3.0e-5  # |Fy| bound
DURATION = 2.5  # time units: frames at t = k * DURATION / (n_frames - 1)
T_PEAK = 1.0  # load reaches its target
T_ZERO = 2.0  # load back to zero (and stays there)
N_FRAMES = 100
STEPS_PER_FRAME = 4
# 3-point rule: exact for the linear P2 stiffness, full rank per element, and within 1.5e-5
# of the 6-point rule on the stiffest-loaded trajectory, at half the cost
QUAD_DEGREE = 2


def load_history(t: np.ndarray | float) -> np.ndarray:
    """Load factor in [0, 1] at times ``t``: clamped cubic spline 0 -> 1 -> 0, then 0."""
    t = np.asarray(t, dtype=np.float64)
    up = np.clip(t / T_PEAK, 0.0, 1.0)
    down = np.clip((T_ZERO - t) / (T_ZERO - T_PEAK), 0.0, 1.0)
    s = np.where(t <= T_PEAK, up, down)
    return s * s * (3 - 2 * s)


def beam_mesh(length: float, height: float, mesh_size: float) -> tuple[np.ndarray, np.ndarray]:
    """Structured P1 mesh of ``[0, L] x [-H/2, H/2]``: ``nodes [N, 2]``, CCW ``cells [F, 3]``.

    ``round(L / h)`` elements along the beam and ``max(2, round(H / h))`` through the height.
    """
    if min(length, height, mesh_size) <= 0:
        raise ValueError(
            f"beam length, height and mesh size must be > 0, got {length}, {height}, {mesh_size}"
        )
    nx = max(1, int(round(length / mesh_size)))
    ny = max(2, int(round(height / mesh_size)))
    nodes, cells = trapezoid_mesh(nx + 1, ny + 1, length, length, height)
    return nodes + np.array([0.5 * length, -0.5 * height]), cells


def sample_trajectory_inputs(rng: np.random.Generator) -> dict:
    """Geometry and load targets of one trajectory (the order of the draws is fixed)."""
    geo = {
        name: float(np.clip(rng.normal(*mean_std), *CLIP[name]))
        for name, mean_std in (("length", LENGTH), ("height", HEIGHT), ("mesh_size", MESH_SIZE))
    }
    geo["force"] = (float(rng.uniform(-FORCE_X, FORCE_X)), float(rng.uniform(-FORCE_Y, FORCE_Y)))
    return geo


def simulate_beam(
    young: float,
    poisson: float,
    tau: float,
    length: float,
    height: float,
    mesh_size: float,
    force: tuple[float, float],
    n_frames: int = N_FRAMES,
    steps_per_frame: int = STEPS_PER_FRAME,
    duration: float = DURATION,
    history=load_history,
    degree: int = QUAD_DEGREE,
) -> dict:
    """Simulate one cantilever; ``history(t)`` scales the end load ``force`` (total, [2]).

    Returns ``mesh_pos`` float32 ``[T, N, 2]`` (P1 vertices), ``cells`` int32 ``[F, 3]``,
    ``node_type`` int8 ``[N]``, ``node_load`` float32 ``[T, N, 2]`` (P1-consistent nodal
    forces of the end traction at each frame), ``boundary [E, 2]`` (P1 boundary edges),
    ``times [T]``, ``tip [T, 2]`` (displacement of the right-edge mid-height node, from the
    P2 solution), ``positions_p2 [T, N2, 2]`` float64 and ``newton_iterations``.
    """
    nodes, cells = beam_mesh(length, height, mesh_size)
    nodes2, cells2, _ = p2_mesh(nodes, cells)
    n1, n2 = len(nodes), len(nodes2)
    clamped2 = np.isclose(nodes2[:, 0], 0.0)
    right2 = np.isclose(nodes2[:, 0], length)
    traction = np.asarray(force, dtype=np.float64) / height  # force per unit edge length
    edges3 = p2_boundary_edges(cells2)
    end3 = edges3[right2[edges3].all(axis=1)]
    unit2 = edge_load_p2(n2, end3, traction, nodes2)  # load at factor 1 [N2, 2]
    problem = KelvinVoigtP2(nodes2, cells2, clamped2, young, poisson, tau, degree=degree)
    res = problem.simulate(
        lambda t: history(t) * unit2,
        duration,
        (n_frames - 1) * steps_per_frame,
        record_every=steps_per_frame,
    )
    pos2 = nodes2 + res["displacements"]  # [T, N2, 2]
    unit1 = edge_load_p1(n1, end3[:, :2], traction, nodes)
    factor = history(res["times"])
    tip = int(np.flatnonzero(right2 & np.isclose(nodes2[:, 1], 0.0))[0])
    return {
        "mesh_pos": pos2[:, :n1].astype(np.float32),
        "cells": cells.astype(np.int32),
        "node_type": clamped2[:n1].astype(np.int8),
        "node_load": (factor[:, None, None] * unit1[None]).astype(np.float32),
        "boundary": boundary_edges(cells),
        "times": res["times"],
        "tip": res["displacements"][:, tip],
        "positions_p2": pos2,
        "newton_iterations": res["newton_iterations"],
    }
