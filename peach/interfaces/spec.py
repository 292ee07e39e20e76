"""What a model plugin is told about the scene it is built for."""

from __future__ import annotations

from dataclasses import dataclass


@dataclass(frozen=True)
class ModelSpec:
    dim: int  # spatial dimension D
    n_params: int  # physical parameters per task A
    n_frames: int  # mesh frames per trajectory T
    n_observed: int  # observed point-cloud frames K
    n_points: int  # points per cloud P
    latent_dim: int = 128  # size d of the material latent r
    n_node_types: int = 4
    has_load: bool = False  # whether targets carry node_load
    disp_scale: float = 1.0  # RMS displacement from x0 of predicted nodes (Stats.disp_scale)
    # median nearest-neighbour distance in an observed cloud of n_points (Stats.point_spacing)
    point_spacing: float | None = None
