"""Sensing: virtual cameras (ray casting), farthest point sampling and SDF targets.

Turns simulated mesh trajectories into what the dataset stores besides the mesh:
``pc_pos``/``pc_type``/``pc_frames`` (observed point clouds) and ``sdf_query``/``sdf_value``
(signed distance to the deformable object), see the dataset format in the design notes.
"""

from peach.sensing.fps import farthest_point_sample, farthest_point_sample_torch
from peach.sensing.observe2d import observe_2d, sdf_targets_2d
from peach.sensing.observe3d import observe_3d
from peach.sensing.raycast2d import Camera2D, cast_cameras_2d, cast_rays_2d
from peach.sensing.raycast3d import Camera3D, cast_cameras_3d
from peach.sensing.record import sensed_record
from peach.sensing.sdf2d import sample_sdf_queries, signed_distance_2d
from peach.sensing.sdf3d import sample_sdf_queries_3d, sdf_targets_3d, signed_distance_3d

__all__ = [
    "Camera2D",
    "cast_cameras_2d",
    "cast_rays_2d",
    "farthest_point_sample",
    "farthest_point_sample_torch",
    "observe_2d",
    "sample_sdf_queries",
    "sdf_targets_2d",
    "signed_distance_2d",
    "Camera3D",
    "cast_cameras_3d",
    "observe_3d",
    "sample_sdf_queries_3d",
    "sdf_targets_3d",
    "signed_distance_3d",
    "sensed_record",
]
