"""Deforming Block physics: a clamped neo-Hookean trapezoid indented by a rigid circle.

Settled modelling choices (SI units, plane stress, per unit thickness):

* Block: bottom edge 1 m wide at y = 0, height 1 m ("block size" = 1 m); top width
  U[0.7, 1.3] m and top shift U[-0.2, 0.2] m; 9 x 9 nodes, 128 P1 triangles; bottom edge
  clamped.  E = 1 MPa (rubber-like).  The kinematics do not depend on E: the penalty
  stiffness scales with it, so only energies and forces do.
* Collider: rigid circle, radius U[0.1, 0.4] m; centre x uniform over the middle 80 % of the
  top edge (so that it presses the top surface, not a corner); it starts touching the top
  edge (frame 0 is the undeformed state, zero force) and moves straight down at constant
  speed, 0.25 m / (n_frames - 1) per frame, so the final indentation is 25 % of the height.
* Contact: frictionless penalty, stiffness 3e4 E / h (h ~ 0.125 m element size): with
  1e4 E / h the penetration reached 1.4e-3 h for small colliders on auxetic blocks, with 3e4
  it stayed below 7.1e-4 h (80 sampled trajectories), at the same cost.
* Material: compressible neo-Hookean (see :mod:`peach.fem.neohookean`), whose small-strain
  limit is linear plane-stress elasticity with Poisson ratio ``nu``.
"""

from __future__ import annotations

import numpy as np

from peach.fem import IndentationProblem, boundary_edges, disk_mesh, trapezoid_mesh

YOUNG_MODULUS = 1.0e6  # Pa
BLOCK_SIZE = 1.0  # m: bottom width and height
TOP_WIDTH = (0.7, 1.3)  # x BLOCK_SIZE
TOP_SHIFT = (-0.2, 0.2)  # x BLOCK_SIZE
RADIUS = (0.1, 0.4)  # x BLOCK_SIZE
X_MARGIN = 0.1  # fraction of the top width kept free at each end for the centre
INDENTATION = 0.25  # final collider travel / block height
N_COLLIDER_BOUNDARY = 24  # ring nodes of the collider mesh
CONTACT_STIFFNESS = 3e4  # penalty stiffness in units of E / h


def simulate_block(
    nu: float, rng: np.random.Generator, n_frames: int = 52, nx: int = 9, ny: int = 9
) -> dict:
    """Sample one trajectory's initial condition from ``rng`` and simulate it quasi-statically.

    Returns ``mesh_pos`` float32 ``[T, N_block + N_collider, 2]``, ``cells`` int32 ``[F, 3]``
    (block triangles, then collider triangles with offset indices), ``node_type`` int8 ``[N]``
    (0 free block node, 1 clamped block node, 2 collider node), ``block_nodes``,
    ``block_boundary [E, 2]``, ``collider_boundary [Ec, 2]`` (global node indices),
    ``collider_center`` float64 ``[T, 2]``, ``collider_radius`` and ``diagnostics``
    (``max_penetration_over_h``, ``min_J``, ``work``, ``stored_energy``, ``newton_iterations``).
    """
    top_width = BLOCK_SIZE * rng.uniform(*TOP_WIDTH)
    top_shift = BLOCK_SIZE * rng.uniform(*TOP_SHIFT)
    radius = BLOCK_SIZE * rng.uniform(*RADIUS)
    u = rng.uniform(X_MARGIN, 1 - X_MARGIN)
    height = BLOCK_SIZE
    cx = top_shift + (u - 0.5) * top_width
    travel = INDENTATION * height * np.linspace(0.0, 1.0, n_frames)
    centers = np.stack([np.full(n_frames, cx), height + radius - travel], axis=1)

    nodes, cells = trapezoid_mesh(nx, ny, BLOCK_SIZE, top_width, height, top_shift)
    clamped = np.isclose(nodes[:, 1], 0.0)
    problem = IndentationProblem(
        nodes, cells, clamped, YOUNG_MODULUS, nu, radius, stiffness_factor=CONTACT_STIFFNESS
    )
    result = problem.quasi_static(centers)

    ring, ring_cells = disk_mesh((0.0, 0.0), radius, N_COLLIDER_BOUNDARY)
    nb = len(nodes)
    collider_pos = centers[:, None, :] + ring[None]  # rigid translation
    mesh_pos = np.concatenate([result["positions"], collider_pos], axis=1)
    node_type = np.concatenate([clamped.astype(np.int8), np.full(len(ring), 2, dtype=np.int8)])
    k = np.arange(1, N_COLLIDER_BOUNDARY + 1)
    collider_boundary = nb + np.stack([k, k % N_COLLIDER_BOUNDARY + 1], axis=1)
    return {
        "mesh_pos": mesh_pos.astype(np.float32),
        "cells": np.concatenate([cells, ring_cells + nb]).astype(np.int32),
        "node_type": node_type,
        "block_nodes": nb,
        "block_boundary": boundary_edges(cells),
        "collider_boundary": collider_boundary,
        "collider_center": centers,
        "collider_radius": float(radius),
        "diagnostics": {
            "max_penetration_over_h": float(max(result["max_penetration"].max(), 0.0) / problem.h),
            "min_J": float(result["min_J"].min()),
            "work": float(result["work"]),
            "stored_energy": float(result["stored_energy"]),
            "newton_iterations": int(result["newton_iterations"]),
        },
    }
