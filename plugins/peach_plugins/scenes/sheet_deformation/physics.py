"""Sheet Deformation physics: a clamped square sheet bent by two out-of-plane point forces.

Settled modelling choices (SI units):

* Sheet: 140 mm square, t = 2 mm, on z = 0 centred at the origin; 15 x 15 nodes, 392
  triangles (alternating diagonals); all edge nodes clamped (zero displacement).
* Material: E per task (log-uniform [10, 500] MPa), nu = 0.3. SVK constant-strain membrane
  triangles (small strain, large rotation) plus the quadratic cotan-Laplacian bending energy
  with D = E t^3 / (12 (1 - nu^2)) and a mirrored ghost ring for the clamp
  (:mod:`peach.fem.sheet`). Its central-load deflection is within 6.5 % of Kirchhoff plate
  theory at 15 x 15 nodes and converges to it under refinement.
* Loads: two forces of 20 N each in +z or -z (random sign, independent), fixed direction
  (not follower forces). Each is centred at a point uniform in [-50, 50]^2 mm (at least 20 mm
  from the clamp) and shared equally by the nodes within 10 mm of it (the nearest node alone
  when none is that close, which only happens on meshes coarser than 14 mm). 20 N gives a
  maximum deflection of about 5 t at E = 10 MPa (membrane stiffening already matters there)
  and about 1 t at 500 MPa.
* Load path: frame 0 is the unloaded initial state; the forces ramp linearly to full
  magnitude at the last frame (50 frames: 49 load steps), one quasi-static Newton solve per
  frame (2-3 iterations). The stored ``node_load [T, N, 3]`` is the force on every node at
  every frame (N).
"""

from __future__ import annotations

import numpy as np

from peach.fem.sheet import SheetProblem, square_sheet

SIDE = 0.14  # m
THICKNESS = 0.002  # m
POISSON = 0.3
FORCE = 20.0  # N per force
N_FORCES = 2
LOAD_BOX = 0.05  # m: force centres uniform in [-LOAD_BOX, LOAD_BOX]^2
LOAD_RADIUS = 0.010  # m: nodes within this distance of a centre share its force


def sample_loads(
    nodes: np.ndarray, free: np.ndarray, rng: np.random.Generator
) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Final nodal forces ``[N, 3]`` of ``N_FORCES`` forces, their centres ``[2, 2]`` and signs.

    Each force is split equally among the free ``nodes [N, 3]`` (``free [N]`` bool) within
    ``LOAD_RADIUS`` of its centre, or given to the nearest free node when none is that close.
    """
    centres = rng.uniform(-LOAD_BOX, LOAD_BOX, (N_FORCES, 2))
    signs = rng.choice([-1.0, 1.0], N_FORCES)
    load = np.zeros((len(nodes), 3))
    for c, s in zip(centres, signs, strict=True):
        dist = np.where(free, np.linalg.norm(nodes[:, :2] - c, axis=1), np.inf)
        near = dist <= LOAD_RADIUS * (1 + 1e-9)
        if not near.any():
            near = dist == dist.min()
        load[near, 2] += s * FORCE / near.sum()
    return load, centres, signs


def simulate_sheet(young: float, rng: np.random.Generator, n_frames: int = 50, n: int = 15) -> dict:
    """Sample one trajectory's loads from ``rng`` and simulate it quasi-statically.

    Returns ``mesh_pos`` float32 ``[T, N, 3]``, ``cells`` int32 ``[F, 3]`` (CCW seen from +z,
    so the face normals point up), ``node_type`` int8 ``[N]`` (1 clamped edge, 0 free),
    ``node_load`` float32 ``[T, N, 3]`` (N), ``load_centres [2, 2]``, ``load_signs [2]`` and
    ``diagnostics`` (``newton_iterations``, ``max_abs_w`` in m, ``energy`` at the last frame).
    """
    if n_frames < 2:
        raise ValueError(f"n_frames must be >= 2, got {n_frames}")
    sheet = square_sheet(n, SIDE)
    final, centres, signs = sample_loads(sheet.nodes, ~sheet.edge, rng)
    ramp = np.linspace(0.0, 1.0, n_frames)
    loads = ramp[:, None, None] * final[None]
    problem = SheetProblem(sheet, young, POISSON, THICKNESS)
    result = problem.quasi_static(loads)
    pos = result["positions"]
    return {
        "mesh_pos": pos.astype(np.float32),
        "cells": sheet.cells.astype(np.int32),
        "node_type": sheet.edge.astype(np.int8),
        "node_load": loads.astype(np.float32),
        "load_centres": centres,
        "load_signs": signs,
        "diagnostics": {
            "newton_iterations": int(result["newton_iterations"]),
            "max_abs_w": float(np.abs(pos[:, :, 2]).max()),
            "energy": float(result["energy"][-1]),
        },
    }
