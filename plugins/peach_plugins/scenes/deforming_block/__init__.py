"""Deforming Block (2D): a clamped trapezoid indented by a rigid circle; Poisson ratio per task.

See docs/scenes/deforming_block.md for the physics, units and settled assumptions.
"""

from __future__ import annotations

import numpy as np

from peach.data.retry import retry
from peach.fem.solver import ConvergenceError
from peach.interfaces import Scene, ScenePreset
from peach.sensing import Camera2D, sensed_record
from peach_plugins.scenes.deforming_block.physics import simulate_block

NU_RANGE = (-0.9, 0.49)
# OOD split: the middle half of the range for training; the outer quarters for test_ood
OOD_CUTS = (-0.9 + 0.25 * 1.39, -0.9 + 0.75 * 1.39)  # (-0.5525, 0.1425)
# Two oblique cameras (left and right, above the block): one alone misses a whole side.
CAMERAS = (
    Camera2D(position=(-2.0, 2.2), look_at=(0.0, 0.7), fov_deg=70.0, n_rays=2048),
    Camera2D(position=(2.0, 2.2), look_at=(0.0, 0.7), fov_deg=70.0, n_rays=2048),
)
SCENE_BOX = (np.array([-1.2, -0.1]), np.array([1.2, 1.9]))  # m, for uniform SDF queries
NEAR_SIGMA = 0.02  # m, spread of near-surface SDF queries (~1/6 of an element)
MAX_RETRIES = 5


class DeformingBlock(Scene):
    name = "deforming_block"
    dim = 2
    dt = 1.0  # quasi-static: one stored frame per unit of pseudo-time
    param_names = ("poisson_ratio",)
    param_ranges = {"poisson_ratio": NU_RANGE}
    option_names = ("n_frames", "nx", "ny", "ood")
    presets = {
        # seconds, for tests: coarse 5x5 mesh and 12 frames
        "tiny": ScenePreset.for_tests(4, n_frames=12, nx=5, ny=5),
        # the CPU benchmark scale: a few minutes with jobs=2 (docs/results/data_generation.md)
        "small": ScenePreset(
            tasks={"train": 96, "val": 12, "test": 12},
            trajectories_per_task=16,
        ),
        # `small` with 3x its training tasks (val/test are the same tasks as `small`'s):
        # the data-size lever of the sizing study (docs/results/benchmark.md, Deforming Block)
        "small_more_tasks": ScenePreset(
            tasks={"train": 288, "val": 12, "test": 12},
            trajectories_per_task=16,
        ),
        # the paper's counts
        "paper": ScenePreset(
            tasks={"train": 600, "val": 100, "test": 100},
            trajectories_per_task=16,
        ),
    }
    # The out-of-distribution split (paper, appendix): train/val from the middle of the
    # Poisson range, test_ood from both tails; each in its own data directory
    # (<data_dir>/deforming_block/<preset>_ood/).
    presets |= {
        f"{name}_ood": ScenePreset(
            tasks={"train": p.tasks["train"], "val": p.tasks["val"], "test_ood": p.tasks["test"]},
            trajectories_per_task=p.trajectories_per_task,
            n_points=p.n_points,
            n_sdf_queries=p.n_sdf_queries,
            options={**p.options, "ood": True},
        )
        for name, p in presets.items()
    }

    def sample_params(
        self, rng: np.random.Generator, split: str, preset: ScenePreset
    ) -> np.ndarray:
        if not preset.options.get("ood"):
            return np.array([rng.uniform(*NU_RANGE)])
        lo, hi = OOD_CUTS
        if split == "test_ood":  # uniform over the two tails together
            u = rng.uniform(0.0, (lo - NU_RANGE[0]) + (NU_RANGE[1] - hi))
            return np.array(
                [NU_RANGE[0] + u if u < lo - NU_RANGE[0] else hi + u - (lo - NU_RANGE[0])]
            )
        return np.array([rng.uniform(lo, hi)])

    def generate_trajectory(
        self, params: np.ndarray, rng: np.random.Generator, preset: ScenePreset
    ) -> dict[str, np.ndarray]:
        opts = self.checked_options(preset)
        # a rare initial condition the solver cannot follow is drawn again
        sim = retry(
            lambda: simulate_block(
                float(params[0]),
                rng,
                n_frames=int(opts.get("n_frames", 52)),
                nx=int(opts.get("nx", 9)),
                ny=int(opts.get("ny", 9)),
            ),
            ConvergenceError,
            MAX_RETRIES,
        )
        bodies = [(sim["block_boundary"], 0), (sim["collider_boundary"], 1)]
        return sensed_record(
            sim,
            bodies,
            CAMERAS,
            preset.n_points,
            sim["block_boundary"],
            preset.n_sdf_queries,
            SCENE_BOX,
            NEAR_SIGMA,
            rng,
        )
