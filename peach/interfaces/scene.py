"""The ``Scene`` interface: a data generator (FEM + sensing) with parameter ranges and presets."""

from __future__ import annotations

from abc import ABC, abstractmethod
from collections.abc import Mapping
from dataclasses import dataclass, field
from typing import ClassVar

import numpy as np


@dataclass(frozen=True)
class ScenePreset:
    """Size of one generated dataset.

    ``tasks`` maps a split name (``train``/``val``/``test``/``test_ood``) to its task count.
    """

    tasks: Mapping[str, int]
    trajectories_per_task: int
    n_points: int = 512  # points per observed cloud, P
    n_sdf_queries: int = 256  # SDF queries per observed frame, Q
    options: Mapping[str, object] = field(default_factory=dict)  # scene-specific knobs

    @classmethod
    def for_tests(cls, trajectories_per_task: int = 3, **options: object) -> ScenePreset:
        """The ``tiny`` size every scene has: seconds of generation, 3 / 2 / 2 tasks, clouds
        of 64 points with 32 SDF queries; ``options`` make the scene's mesh coarse."""
        return cls(
            tasks={"train": 3, "val": 2, "test": 2},
            trajectories_per_task=trajectories_per_task,
            n_points=64,
            n_sdf_queries=32,
            options=options,
        )


class Scene(ABC):
    """A family of physical systems; a *task* fixes its physical parameters.

    Subclasses declare the class attributes and implement parameter sampling and the
    generation of one trajectory record (the arrays of one ``traj_XX`` group of the dataset
    format, see ``docs/dataset_format.md``).  Both must be pure functions of the random
    generator they receive, so that a seed fixes the data whatever the number of processes.
    """

    name: ClassVar[str]
    dim: ClassVar[int]  # 2 or 3
    dt: ClassVar[float]  # seconds between stored mesh frames
    param_names: ClassVar[tuple[str, ...]]
    param_ranges: ClassVar[Mapping[str, tuple[float, float]]]  # for normalisation and docs
    presets: ClassVar[Mapping[str, ScenePreset]]
    # parameters sampled log-uniformly: normalised (to [-1, 1]) in log space
    log_params: ClassVar[tuple[str, ...]] = ()
    version: ClassVar[str] = "1"  # bump when the generated data changes
    option_names: ClassVar[tuple[str, ...]] = ()  # the ScenePreset.options keys it reads

    def preset(self, name: str) -> ScenePreset:
        from peach.errors import ConfigError

        if name not in self.presets:
            raise ConfigError(
                f"unknown preset {name!r} for scene {self.name!r}; "
                f"available: {', '.join(self.presets)}"
            )
        return self.presets[name]

    def checked_options(self, preset: ScenePreset) -> dict:
        """``preset.options`` as a dict, refusing keys the scene does not read (a typo in a
        preset would otherwise be silently ignored)."""
        from peach.errors import ConfigError

        unknown = sorted(set(preset.options) - set(self.option_names))
        if unknown:
            raise ConfigError(
                f"unknown {self.name} preset option(s) {unknown}; "
                f"expected some of {list(self.option_names)}"
            )
        return dict(preset.options)

    @abstractmethod
    def sample_params(
        self, rng: np.random.Generator, split: str, preset: ScenePreset
    ) -> np.ndarray:
        """Physical parameters of one task, float64 ``[P]`` in the order of ``param_names``."""

    @abstractmethod
    def generate_trajectory(
        self, params: np.ndarray, rng: np.random.Generator, preset: ScenePreset
    ) -> dict[str, np.ndarray]:
        """Simulate and sense one trajectory of a task.

        Returns the arrays of one trajectory group: ``mesh_pos [T, N, dim]``, ``cells [F, 3]``,
        ``node_type [N]``, ``pc_pos [K, P, dim]``, ``pc_type [K, P]``, ``pc_frames [K]``,
        ``sdf_query [K, Q, dim]``, ``sdf_value [K, Q]`` and optionally ``node_load [T, N, dim]``.
        """
