"""Trampoline (3D): a pre-stretched, clamped rubber membrane hit by a dropped rigid ball.

A task fixes the sheet material (Young's modulus, thickness, Prony series g and tau) and the
ball (diameter, mass); its trajectories differ only in the drop (in-plane position, height).
See docs/scenes/trampoline.md for the physics, units and settled assumptions.
"""

from __future__ import annotations

import numpy as np

from peach.data.retry import retry
from peach.interfaces import Scene, ScenePreset
from peach.sensing import Camera3D, sensed_record
from peach_plugins.scenes.trampoline.explicit import Unstable
from peach_plugins.scenes.trampoline.physics import FRAME_DT, LEAD_FRAMES, simulate_trampoline

E_RANGE = (1.0e6, 5.0e6)  # Pa
THICKNESS_RANGE = (0.15e-3, 0.40e-3)  # m, of the stress-free sheet
G_RANGE = (0.01, 0.3)
TAU_RANGE = (1.0e-2, 1.0e1)  # s, log-uniform
DIAMETERS = tuple(round(0.015 + 0.005 * k, 3) for k in range(9))  # 15..55 mm
MASS_RANGE = (0.009, 0.269)  # kg
DENSITY_RANGE = (268.0, 7850.0)  # kg/m^3: PLA at 10 % infill .. steel
# One camera above the sheet, oblique (as the real setup's stereo camera): it sees the top
# of the sheet, into the dent, and the ball up to ~0.3 m above the sheet.
CAMERAS = (Camera3D(position=(0.0, -0.45, 0.45), look_at=(0.0, 0.0, -0.02), fov_deg=60.0),)
SCENE_BOX = (np.array([-0.15, -0.15, -0.20]), np.array([0.15, 0.15, 0.10]))  # m, SDF box
NEAR_SIGMA = 0.005  # m, spread of near-surface SDF queries (about half an element)
MAX_RETRIES = 3  # drops drawn again when the integration diverges even at the smallest step


# 25 x 25 quads: centre-to-corner spacing 7.35 mm at the pre-stretch, below the smallest
# ball radius (7.5 mm); 24 x 24 would be 7.66 mm
N_GRID = 25
OPTIONS = ("n_grid", "n_frames", "ball_subdivisions", "min_diameter")


def _options(preset: ScenePreset) -> dict:
    """The preset's scene options with defaults, checked (a clear error names the option)."""
    opts = dict(preset.options)
    unknown = sorted(set(opts) - set(OPTIONS))
    if unknown:
        raise ValueError(f"unknown trampoline option(s) {unknown}; expected some of {OPTIONS}")
    out = {
        "n_grid": int(opts.get("n_grid", N_GRID)),
        "n_frames": int(opts.get("n_frames", 25)),
        "ball_subdivisions": int(opts.get("ball_subdivisions", 2)),
    }
    if out["n_grid"] < 2:
        raise ValueError(f"option n_grid must be >= 2 quads per side, got {out['n_grid']}")
    if out["n_frames"] <= LEAD_FRAMES:
        raise ValueError(f"option n_frames must be > {LEAD_FRAMES}, got {out['n_frames']}")
    if not 0 <= out["ball_subdivisions"] <= 4:
        raise ValueError(
            f"option ball_subdivisions must be in 0..4, got {out['ball_subdivisions']}"
        )
    return out


def mass_bounds(diameter: float) -> tuple[float, float]:
    """Feasible ball mass (kg) for a diameter (m): the mass range cut by the density range."""
    volume = np.pi / 6.0 * diameter**3
    lo = max(MASS_RANGE[0], DENSITY_RANGE[0] * volume)
    hi = min(MASS_RANGE[1], DENSITY_RANGE[1] * volume)
    if lo > hi:
        raise ValueError(f"no ball mass fits diameter {diameter} m within the density bounds")
    return lo, hi


class Trampoline(Scene):
    version = "3"  # 3: the full 25 x 25 sheet and the small preset's 13 x 13 sheet
    name = "trampoline"
    dim = 3
    dt = FRAME_DT  # s between stored frames (8 ms)
    param_names = (
        "youngs_modulus",
        "thickness",
        "prony_g",
        "prony_tau",
        "ball_diameter",
        "ball_mass",
    )
    option_names = tuple(OPTIONS)
    param_ranges = {
        "youngs_modulus": E_RANGE,
        "thickness": THICKNESS_RANGE,
        "prony_g": G_RANGE,
        "prony_tau": TAU_RANGE,
        "ball_diameter": (DIAMETERS[0], DIAMETERS[-1]),
        "ball_mass": MASS_RANGE,
    }
    log_params = ("prony_tau",)
    presets = {
        # seconds, for tests: 8 x 8 quads (145 nodes; the spacing needs balls >= 40 mm),
        # a 42-node ball, 9 frames
        "tiny": ScenePreset.for_tests(n_grid=8, n_frames=9, ball_subdivisions=1, min_diameter=0.04),
        # the CPU benchmark scale (docs/scenes/trampoline.md): a 13 x 13 sheet (365 nodes,
        # spacing 14.1 mm at the pre-stretch, so balls from 30 mm) and a 42-node ball make a
        # graph 3.6x smaller than the full sheet's, which a CPU training budget can afford
        "small": ScenePreset(
            tasks={"train": 64, "val": 8, "test": 8},
            trajectories_per_task=10,
            n_points=1024,
            n_sdf_queries=256,
            options={"n_grid": 13, "min_diameter": 0.03, "ball_subdivisions": 1},
        ),
        # the paper's counts
        "paper": ScenePreset(
            tasks={"train": 600, "val": 100, "test": 100},
            trajectories_per_task=10,
            n_points=1024,
            n_sdf_queries=256,
        ),
    }

    def sample_params(
        self, rng: np.random.Generator, split: str, preset: ScenePreset
    ) -> np.ndarray:
        """E, t, g uniform; tau log-uniform; diameter uniform over the 5 mm steps (from the
        preset's ``min_diameter``); mass uniform over the masses that respect both the mass
        range and the density range for that diameter (the same as drawing the mass uniformly
        from [0.009, 0.269] kg and rejecting densities outside [268, 7850] kg/m^3)."""
        d_min = float(preset.options.get("min_diameter", DIAMETERS[0]))
        diameters = [d for d in DIAMETERS if d >= d_min - 1e-12]
        if not diameters:
            raise ValueError(
                f"option min_diameter = {d_min} m leaves no ball diameter; expected <= "
                f"{DIAMETERS[-1]} m"
            )
        young = rng.uniform(*E_RANGE)
        thickness = rng.uniform(*THICKNESS_RANGE)
        g = rng.uniform(*G_RANGE)
        tau = float(np.exp(rng.uniform(*np.log(TAU_RANGE))))
        diameter = diameters[int(rng.integers(len(diameters)))]
        mass = rng.uniform(*mass_bounds(diameter))
        return np.array([young, thickness, g, tau, diameter, mass])

    def generate_trajectory(
        self, params: np.ndarray, rng: np.random.Generator, preset: ScenePreset
    ) -> dict[str, np.ndarray]:
        opts = _options(preset)
        young, thickness, g, tau, diameter, mass = (float(p) for p in params)
        # not seen in testing (step halving sufficed): another drop is drawn from rng
        sim = retry(
            lambda: simulate_trampoline(young, thickness, g, tau, diameter, mass, rng, **opts),
            Unstable,
            MAX_RETRIES,
        )
        bodies = [(sim["sheet_cells"], 0), (sim["ball_cells"], 1)]
        # the SDF is that of the deformable sheet, whose nodes come first
        return sensed_record(
            sim,
            bodies,
            CAMERAS,
            preset.n_points,
            sim["sheet_cells"],
            preset.n_sdf_queries,
            SCENE_BOX,
            NEAR_SIGMA,
            rng,
            sdf_nodes=int(sim["n_sheet"]),
        )
