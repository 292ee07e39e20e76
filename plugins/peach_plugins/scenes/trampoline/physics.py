"""Trampoline physics: a pre-stretched clamped rubber membrane hit by a dropped rigid ball.

Settled modelling choices (SI units; see docs/scenes/trampoline.md):

* Sheet: stress-free square of 245 mm, pre-stretched equibiaxially to 260 mm and clamped on
  its edge (the rigid frame); 25 x 25 quads with a centre node each (1,301 nodes, 2,500
  constant-strain triangles).  Incompressible neo-Hookean (``membrane.py``), E per task,
  thickness t0 per task (of the stress-free sheet), rubber density 1,100 kg/m^3, lumped mass.
* Viscoelasticity: one-term Prony series (``prony.py``) on the membrane stress; the prestretch
  is taken as held long enough to have relaxed fully, so the initial tension is
  (1 - g) sigma_e(prestretch) and the sheet is in exact equilibrium at rest.
* Ball: rigid sphere, diameter and mass per task, meshed as an icosphere (162 nodes); it only
  translates.  Gravity 9.81 m/s^2 acts on the ball only (the paper's concentrated force at
  its centre of mass; the sheet's own weight, ~1-4 Pa, is left out so that the flat
  pre-stretched sheet is the exact initial state).
* Drop: released at rest with its lowest point at height U[120, 280] mm above the sheet,
  above an in-plane point (x, y), each coordinate Gaussian with sigma 37.5 mm truncated to
  +-75 mm.  The free fall is analytic up to the last integration step before contact.
* Stored window: 25 frames, 8 ms apart (``FRAME_DT``); frame 0 is ``LEAD_FRAMES`` = 2 frames
  (16 ms) before the ball first touches the sheet.  Frame 0 is the trajectory's initial state:
  the sheet at rest, the ball in free fall at a height above the sheet that fixes its speed
  (gap_0 = v_c t_lead - g t_lead^2 / 2 with v_c = sqrt(2 g h), monotone in h).
* Integration: explicit central differences with h <= 0.9 * 2 / omega_max (power iteration at
  the initial state), rounded down so that a whole number of steps spans a frame; if the run
  diverges (``explicit.Unstable``) it is repeated with h halved (at most 3 times).
"""

from __future__ import annotations

import numpy as np

from peach_plugins.scenes.trampoline.ball import ball_mesh
from peach_plugins.scenes.trampoline.explicit import Ball, Unstable, integrate, max_frequency
from peach_plugins.scenes.trampoline.membrane import Membrane, grid_with_centres
from peach_plugins.scenes.trampoline.prony import Prony

SIZE_REF = 0.245  # m, stress-free edge length
SIZE = 0.260  # m, pre-stretched (clamped) edge length
DENSITY = 1100.0  # kg/m^3, natural rubber
GRAVITY = 9.81  # m/s^2
FRICTION = 0.7  # Coulomb coefficient, ball-sheet
HEIGHT = (0.120, 0.280)  # m, drop height of the ball's lowest point
XY_LIMIT = 0.075  # m, truncation of the in-plane drop position
XY_SIGMA = 0.0375  # m, standard deviation of the in-plane drop position
FRAME_DT = 0.008  # s between stored frames
LEAD_FRAMES = 2  # stored frames before first contact
SAFETY = 0.9  # fraction of the critical explicit step
MAX_HALVINGS = 3  # step halvings tried when the integration diverges


def truncated_normal(rng: np.random.Generator, sigma: float, limit: float, size: int) -> np.ndarray:
    """``size`` draws of N(0, sigma^2) truncated to [-limit, limit] (rejection per value)."""
    out = rng.normal(0.0, sigma, size)
    while (bad := np.abs(out) > limit).any():
        out[bad] = rng.normal(0.0, sigma, int(bad.sum()))
    return out


def simulate_trampoline(
    young: float,
    thickness: float,
    prony_g: float,
    prony_tau: float,
    ball_diameter: float,
    ball_mass: float,
    rng: np.random.Generator,
    n_frames: int = 25,
    n_grid: int = 25,
    ball_subdivisions: int = 2,
    drop: tuple[float, float, float] | None = None,
    gravity: float = GRAVITY,
    friction: float = FRICTION,
) -> dict:
    """Draw one drop (in-plane position, height) from ``rng`` and simulate it.

    ``drop = (x, y, height)`` overrides the draw (tests).  Returns ``mesh_pos`` float32
    ``[T, N_sheet + N_ball, 3]``, ``cells`` int32 ``[F, 3]`` (sheet triangles with +z normals,
    then the ball's outward triangles offset by N_sheet), ``node_type`` int8 ``[N]`` (0 free
    sheet, 1 clamped edge, 3 ball), ``n_sheet``, ``sheet_cells [Fs, 3]``, ``ball_cells [Fb, 3]``
    (global indices), ``ball_centre`` float64 ``[T, 3]``, ``ball_velocity [T, 3]``, ``times
    [T]`` (s since release) and ``diagnostics`` (``h``, ``steps``, ``max_penetration`` (m),
    ``contact_steps``, ``halvings``, ``drop``).
    """
    if n_frames <= LEAD_FRAMES:
        raise ValueError(f"n_frames must exceed LEAD_FRAMES = {LEAD_FRAMES}, got {n_frames}")
    if drop is None:
        px, py = truncated_normal(rng, XY_SIGMA, XY_LIMIT, 2)
        height = float(rng.uniform(*HEIGHT))
    else:
        px, py, height = (float(d) for d in drop)
    radius = 0.5 * ball_diameter
    ref, cells, boundary = grid_with_centres(n_grid, SIZE_REF)
    membrane = Membrane(ref, cells, young, thickness, DENSITY)
    x0 = np.concatenate([SIZE / SIZE_REF * ref, np.zeros((len(ref), 1))], axis=1)
    free = ~boundary
    s_e0 = membrane.elastic_stress(*membrane.deformation(x0))
    omega = max_frequency(membrane, x0, free)

    # analytic free fall from rest with the centre at radius + height
    t_contact = np.sqrt(2.0 * height / gravity)
    t0 = t_contact - LEAD_FRAMES * FRAME_DT
    times = t0 + FRAME_DT * np.arange(n_frames)

    def fall(t: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        c = np.stack(
            [np.full_like(t, px), np.full_like(t, py), radius + height - 0.5 * gravity * t**2],
            axis=-1,
        )
        vel = np.stack([np.zeros_like(t), np.zeros_like(t), -gravity * t], axis=-1)
        return c, vel

    # the explicit step is SAFETY times the critical one, halved on divergence: a dense
    # ball dropped on the softest, thinnest sheets can need it once the sheet wraps the ball
    for halvings in range(MAX_HALVINGS + 1):
        per_frame = int(np.ceil(FRAME_DT / (SAFETY * 0.5**halvings * 2.0 / omega)))
        h = FRAME_DT / per_frame
        # the integration starts on the step grid at the last step before contact
        t_start = t0 + np.floor((t_contact - t0) / h) * h
        pre = times <= t_start + 1e-9 * h
        c_s, v_s = fall(np.array([t_start]))
        ball = Ball(c_s[0], v_s[0], ball_mass, radius, friction)
        record_at = np.round((times[~pre] - t_start) / h).astype(np.int64)
        prony = Prony(prony_g, prony_tau, h, s_e0)
        try:
            tr = integrate(
                membrane, prony, x0, np.zeros_like(x0), free, h, record_at, ball, gravity
            )
            break
        except Unstable:
            if halvings == MAX_HALVINGS:
                raise
    c_pre, v_pre = fall(times[pre])
    sheet = np.concatenate([np.repeat(x0[None], pre.sum(), 0), tr["x"]])
    centre = np.concatenate([c_pre, tr["centre"]])
    velocity = np.concatenate([v_pre, tr["velocity"]])

    offsets, ball_faces = ball_mesh(radius, ball_subdivisions)
    ns = len(ref)
    mesh_pos = np.concatenate([sheet, centre[:, None, :] + offsets[None]], axis=1)
    node_type = np.concatenate([boundary.astype(np.int8), np.full(len(offsets), 3, np.int8)])
    return {
        "mesh_pos": mesh_pos.astype(np.float32),
        "cells": np.concatenate([cells, ball_faces + ns]).astype(np.int32),
        "node_type": node_type,
        "n_sheet": ns,
        "sheet_cells": cells,
        "ball_cells": ball_faces + ns,
        "ball_centre": centre,
        "ball_velocity": velocity,
        "times": times,
        "diagnostics": {
            "h": h,
            "steps": int(record_at[-1]),
            "max_penetration": float(tr["max_penetration"]),
            "contact_steps": int(tr["contact_steps"]),
            "halvings": halvings,
            "drop": (px, py, height),
        },
    }
