"""Bending Beam (2D): a clamped viscoelastic cantilever under a smooth end load.

A task fixes (E, nu, tau); its trajectories differ in the beam's length, height, mesh size and
the end load's target.  See docs/scenes/bending_beam.md for the physics, units and settled
assumptions.
"""

from __future__ import annotations

import numpy as np

from peach.data.retry import retry
from peach.fem.solver import ConvergenceError
from peach.interfaces import Scene, ScenePreset
from peach.sensing import Camera2D, sensed_record
from peach_plugins.scenes.bending_beam.physics import (
    DURATION,
    N_FRAMES,
    STEPS_PER_FRAME,
    sample_trajectory_inputs,
    simulate_beam,
)

PARAM_RANGES = {
    "youngs_modulus": (0.5, 5.0),  # log-uniform
    "poisson_ratio": (0.0, 0.45),  # uniform
    "relaxation_time": (0.05, 0.5),  # log-uniform
}
# One camera far above and one far below the beam: each sees one face over the whole
# deflection range (tip up to ~0.8 L = 12 units off the axis for the longest, softest beams).
CAMERAS = (
    Camera2D(position=(6.0, 30.0), look_at=(6.0, 0.0), fov_deg=90.0, n_rays=2048),
    Camera2D(position=(6.0, -30.0), look_at=(6.0, 0.0), fov_deg=90.0, n_rays=2048),
)
SDF_MARGIN = 0.5  # units around the swept bounding box of the trajectory for uniform queries
NEAR_SIGMA = 0.05  # spread of near-surface SDF queries (~ H / 6)
MAX_RETRIES = 5


def _log_uniform(rng: np.random.Generator, lo: float, hi: float) -> float:
    return float(np.exp(rng.uniform(np.log(lo), np.log(hi))))


class BendingBeam(Scene):
    name = "bending_beam"
    dim = 2
    dt = DURATION / (N_FRAMES - 1)  # time units between stored frames
    param_names = ("youngs_modulus", "poisson_ratio", "relaxation_time")
    param_ranges = PARAM_RANGES
    option_names = ("mesh_scale", "steps_per_frame")
    log_params = ("youngs_modulus", "relaxation_time")
    version = "2"  # 2: the small preset's elements 3x the drawn size
    presets = {
        # seconds, for tests: element size x 2.5 (~20 x 2 elements), one BDF2 step per frame
        "tiny": ScenePreset.for_tests(mesh_scale=2.5, steps_per_frame=1),
        # the CPU benchmark scale. Elements 3x the drawn size (~17 x 2, ~54 nodes): nodes
        # beyond an 8-block simulator's reach from the loaded edge carry 3 % of the motion,
        # against 41 % at the drawn size (~50 hops); the tip stays within 0.6 % of the drawn
        # size's (docs/scenes/bending_beam.md, "The small mesh").
        "small": ScenePreset(
            tasks={"train": 48, "val": 8, "test": 8},
            trajectories_per_task=10,
            options={"mesh_scale": 3.0},
        ),
        # the paper's counts
        "paper": ScenePreset(
            tasks={"train": 380, "val": 60, "test": 60},
            trajectories_per_task=10,
        ),
    }

    def sample_params(
        self, rng: np.random.Generator, split: str, preset: ScenePreset
    ) -> np.ndarray:
        r = PARAM_RANGES
        return np.array(
            [
                _log_uniform(rng, *r["youngs_modulus"]),
                float(rng.uniform(*r["poisson_ratio"])),
                _log_uniform(rng, *r["relaxation_time"]),
            ]
        )

    def generate_trajectory(
        self, params: np.ndarray, rng: np.random.Generator, preset: ScenePreset
    ) -> dict[str, np.ndarray]:
        opts = self.checked_options(preset)
        mesh_scale = float(opts.get("mesh_scale", 1.0))
        steps = int(opts.get("steps_per_frame", STEPS_PER_FRAME))
        if mesh_scale <= 0 or steps < 1:
            raise ValueError(
                f"bending_beam options: mesh_scale must be > 0 and steps_per_frame >= 1, "
                f"got {mesh_scale} and {steps}"
            )
        young, poisson, tau = (float(p) for p in params)

        def draw() -> dict[str, np.ndarray]:
            inputs = sample_trajectory_inputs(rng)
            inputs["mesh_size"] *= mesh_scale
            return simulate_beam(young, poisson, tau, **inputs, steps_per_frame=steps)

        # a rare history the solver cannot follow: another geometry and load are drawn
        sim = retry(draw, ConvergenceError, MAX_RETRIES)
        pos = sim["mesh_pos"].astype(np.float64).reshape(-1, 2)
        box = (pos.min(axis=0) - SDF_MARGIN, pos.max(axis=0) + SDF_MARGIN)
        return sensed_record(
            sim,
            [(sim["boundary"], 0)],
            CAMERAS,
            preset.n_points,
            sim["boundary"],
            preset.n_sdf_queries,
            box,
            NEAR_SIGMA,
            rng,
        )
