"""Explicit central-difference integration of the membrane + rigid ball, and its stable step.

Central differences (velocities at half steps, positions at whole steps): a_n = M^-1 f(x_n),
v_{n+1/2} = v_{n-1/2} + h a_n, x_{n+1} = x_n + h v_{n+1/2}, then the kinematic contact
corrector (``ball.sphere_contact``) and the Prony update of the stress at x_{n+1}.  Started
from rest-or-given velocities with v_{1/2} = v_0 + h/2 a_0.  The scheme is exact for a
constant acceleration, so the ball's free flight is exactly ballistic.  No numerical damping
is added: the only dissipation is the material's viscosity and the (inelastic, node-level)
kinematic contact.
"""

from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np

from peach_plugins.scenes.trampoline.ball import closest_points, sphere_contact
from peach_plugins.scenes.trampoline.membrane import Membrane
from peach_plugins.scenes.trampoline.prony import Prony


def max_frequency(
    membrane: Membrane, x: np.ndarray, free: np.ndarray, n_iter: int = 80, seed: int = 0
) -> float:
    """Largest angular frequency (rad/s) of M^-1 K at positions x [N, 3] by power iteration.

    K is the elastic (instantaneous) tangent, applied as a central difference of the internal
    forces, restricted to the ``free [N]`` nodes; the Rayleigh quotient v^T K v / v^T M v of the
    final iterate is returned as omega_max^2.  A fixed seed keeps the result deterministic.
    """
    rng = np.random.default_rng(seed)
    m = membrane.mass[:, None]
    scale = 1e-7 * np.ptp(x[:, :2])

    def k_times(u: np.ndarray) -> np.ndarray:
        fp = membrane.forces(*_cols(membrane, x + scale * u))
        fm = membrane.forces(*_cols(membrane, x - scale * u))
        out = -(fp - fm) / (2 * scale)
        out[~free] = 0.0
        return out

    u = rng.standard_normal(x.shape)
    u[~free] = 0.0
    lam = 0.0
    for _ in range(n_iter):
        u /= np.sqrt(np.sum(m * u * u))
        ku = k_times(u)
        lam = float(np.sum(u * ku))  # Rayleigh quotient (u is M-normalised)
        u = ku / m
    return float(np.sqrt(max(lam, 0.0)))


def _cols(membrane: Membrane, x: np.ndarray) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    f1, f2 = membrane.deformation(x)
    return f1, f2, membrane.elastic_stress(f1, f2)


MAX_SPEED = 25.0  # m/s: far above any physical node speed here (drops hit at < 2.4 m/s)
MIN_AREA_RATIO = 0.05  # current/reference area of a triangle below which it counts as crushed


class Unstable(RuntimeError):
    """The explicit integration diverged (non-finite state, runaway speeds or a crushed
    triangle); the caller retries with a smaller step."""


REACH_EVERY = 20  # steps between refreshes of the longest-edge bound of the contact search
REACH_MARGIN = 1.5  # edges grow by far less than 50 % in REACH_EVERY steps


def max_edge_length(x: np.ndarray, cells: np.ndarray) -> float:
    """Longest triangle edge (m) at positions x [N, 3]."""
    t = x[cells]
    return float(np.sqrt(((t - np.roll(t, 1, axis=1)) ** 2).sum(2).max()))


@dataclass
class Ball:
    """Rigid ball: ``centre [3]`` (m), ``velocity [3]`` (m/s), ``mass`` (kg), ``radius`` (m)."""

    centre: np.ndarray
    velocity: np.ndarray
    mass: float
    radius: float
    friction: float = 0.7


@dataclass
class Trace:
    """Recorded states: ``x [K, N, 3]``, ball ``centre [K, 3]`` and ``velocity [K, 3]`` (at
    the whole step, the mean of the neighbouring half-step velocities), membrane kinetic
    energy ``kinetic [K]`` (J), elastic strain energy ``strain [K]`` (J), ``max_penetration``
    (m, the deepest membrane node inside the sphere after the corrector over all steps) and
    ``contact_steps`` (steps with at least one contact point).  The penetration is measured
    at the recorded states, as the ball radius minus the distance from its centre to the
    closest point of the sheet's triangles."""

    x: list = field(default_factory=list)
    centre: list = field(default_factory=list)
    velocity: list = field(default_factory=list)
    kinetic: list = field(default_factory=list)
    strain: list = field(default_factory=list)
    max_penetration: float = -np.inf
    contact_steps: int = 0

    def arrays(self) -> dict[str, np.ndarray]:
        return {
            "x": np.asarray(self.x),
            "centre": np.asarray(self.centre),
            "velocity": np.asarray(self.velocity),
            "kinetic": np.asarray(self.kinetic),
            "strain": np.asarray(self.strain),
            "max_penetration": np.float64(self.max_penetration),
            "contact_steps": np.int64(self.contact_steps),
        }


def integrate(
    membrane: Membrane,
    prony: Prony,
    x: np.ndarray,
    v: np.ndarray,
    free: np.ndarray,
    h: float,
    record_at: np.ndarray,
    ball: Ball | None = None,
    gravity: float = 9.81,
    energies: bool = False,
) -> dict[str, np.ndarray]:
    """Advance from positions x [N, 3] and velocities v [N, 3] in steps of ``h`` up to the
    last of the increasing step indices ``record_at [K]`` (0 = the start), recording the state
    at each of them.  ``prony`` holds the stress state of x (updated in place), ``ball`` is
    updated in place.  Gravity (along -z) acts on the ball only.  Returns ``Trace.arrays``;
    energies are computed only when ``energies`` (they cost an energy evaluation each)."""
    record_at = np.asarray(record_at, np.int64)
    x, v = np.array(x, float), np.array(v, float)
    inv_mass = np.where(free, 1.0 / membrane.mass, 0.0)
    im = inv_mass[:, None]  # clamped nodes: zero acceleration, so they never move
    g = np.array([0.0, 0.0, -gravity])
    tr = Trace()
    f1, f2 = membrane.deformation(x)
    a = membrane.forces(f1, f2, prony.stress()) * im

    def record(v_whole: np.ndarray, V_whole: np.ndarray | None, step: int) -> None:
        speed = np.sqrt(np.einsum("ij,ij->i", v_whole, v_whole).max())
        area = np.sqrt(np.maximum(c11 * c22 - c12 * c12, 0.0))  # current / reference area
        if not (np.isfinite(speed) and speed < MAX_SPEED and area.min() > MIN_AREA_RATIO):
            raise Unstable(f"explicit integration diverged at step {step} (h = {h:.3g} s)")
        if ball is not None:
            q, _ = closest_points(x[membrane.cells], ball.centre)
            gap = np.sqrt(((q - ball.centre) ** 2).sum(1)).min()
            tr.max_penetration = max(tr.max_penetration, float(ball.radius - gap))
        tr.x.append(x.copy())
        if ball is not None:
            tr.centre.append(ball.centre.copy())
            tr.velocity.append(V_whole.copy())
        if energies:
            tr.kinetic.append(0.5 * float(np.sum(membrane.mass[:, None] * v_whole**2)))
            tr.strain.append(membrane.energy(x))

    wanted = set(record_at.tolist())
    if 0 in wanted:
        c11, c22, c12 = membrane.metric(f1, f2)
        record(v, None if ball is None else ball.velocity, 0)
    v_half = v  # becomes v_{1/2} below
    v_half += 0.5 * h * a
    V_half = None if ball is None else ball.velocity + 0.5 * h * g
    for step in range(1, int(record_at[-1]) + 1):
        x += h * v_half
        if ball is not None:
            if (step - 1) % REACH_EVERY == 0:
                reach = REACH_MARGIN * max_edge_length(x, membrane.cells)
            ball.centre = ball.centre + h * V_half
            ball.centre, V_half, n_contact = sphere_contact(
                x,
                v_half,
                inv_mass,
                membrane.cells,
                ball.centre,
                V_half,
                ball.mass,
                ball.radius,
                h,
                ball.friction,
                reach,
            )
            tr.contact_steps += n_contact > 0
        f1, f2 = membrane.deformation(x)
        a = membrane.forces(f1, f2, prony.step(membrane.elastic_stress(f1, f2))) * im
        if step in wanted:
            # whole-step velocity v_n = v_{n-1/2} + h/2 a_n
            v_whole = v_half + 0.5 * h * a
            c11, c22, c12 = membrane.metric(f1, f2)
            record(v_whole, None if ball is None else V_half + 0.5 * h * g, step)
        v_half += h * a
        if ball is not None:
            V_half = V_half + h * g
    if ball is not None:
        ball.velocity = V_half - 0.5 * h * g
    return tr.arrays()
