"""Sheet Deformation (3D): a clamped square sheet bent by two out-of-plane forces; E per task.

See docs/scenes/sheet_deformation.md for the physics, units and settled assumptions.
"""

from __future__ import annotations

import numpy as np

from peach.data.retry import retry
from peach.fem.solver import ConvergenceError
from peach.interfaces import Scene, ScenePreset
from peach.sensing import Camera3D, sensed_record
from peach_plugins.scenes.sheet_deformation.physics import simulate_sheet

E_RANGE = (10.0e6, 500.0e6)  # Pa, sampled log-uniformly
# One static camera above the sheet, oblique (45 deg elevation) so that out-of-plane
# deflections show up as shifts along its image rows; the top surface is seen entirely.
CAMERA_POSITION = (0.0, -0.2, 0.2)  # m
SCENE_BOX = (np.array([-0.07, -0.07, -0.03]), np.array([0.07, 0.07, 0.03]))  # m, SDF queries
NEAR_SIGMA = 0.003  # m, spread of near-surface SDF queries (~1/3 of an element)
MAX_RETRIES = 5


def camera(width: int, height: int) -> Camera3D:
    """The scene's camera at a given resolution (pixels)."""
    return Camera3D(
        position=CAMERA_POSITION, look_at=(0.0, 0.0, 0.0), fov_deg=45.0, width=width, height=height
    )


class SheetDeformation(Scene):
    name = "sheet_deformation"
    dim = 3
    dt = 1.0  # quasi-static: one stored frame per unit of pseudo-time (load ramp)
    param_names = ("youngs_modulus",)
    param_ranges = {"youngs_modulus": E_RANGE}
    option_names = ("n_frames", "n", "camera_px")
    log_params = ("youngs_modulus",)
    presets = {
        # seconds, for tests: coarse 7x7 mesh, 8 frames, a small camera image
        "tiny": ScenePreset.for_tests(n_frames=8, n=7, camera_px=(64, 48)),
        # the CPU benchmark scale (docs/results/data_generation.md)
        "small": ScenePreset(
            tasks={"train": 64, "val": 8, "test": 8},
            trajectories_per_task=16,
        ),
        # the paper's counts
        "paper": ScenePreset(
            tasks={"train": 460, "val": 50, "test": 50},
            trajectories_per_task=16,
        ),
    }

    def sample_params(
        self, rng: np.random.Generator, split: str, preset: ScenePreset
    ) -> np.ndarray:
        lo, hi = np.log(E_RANGE)
        return np.array([np.exp(rng.uniform(lo, hi))])

    def generate_trajectory(
        self, params: np.ndarray, rng: np.random.Generator, preset: ScenePreset
    ) -> dict[str, np.ndarray]:
        opts = self.checked_options(preset)
        width, height = opts.get("camera_px", (160, 120))
        # a load case the solver cannot follow (not seen so far) is drawn again
        sim = retry(
            lambda: simulate_sheet(
                float(params[0]),
                rng,
                n_frames=int(opts.get("n_frames", 50)),
                n=int(opts.get("n", 15)),
            ),
            ConvergenceError,
            MAX_RETRIES,
        )
        return sensed_record(
            sim,
            [(sim["cells"], 0)],
            [camera(int(width), int(height))],
            preset.n_points,
            sim["cells"],
            preset.n_sdf_queries,
            SCENE_BOX,
            NEAR_SIGMA,
            rng,
        )
