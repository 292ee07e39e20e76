"""The stored record of one simulated trajectory: its mesh plus what the sensors saw.

Every scene stores the same fields (docs/dataset_format.md); only the bodies, cameras and
SDF box differ, so the scenes hand those over and this module does the sensing in a fixed
order (observe, then SDF queries), which keeps the random stream, and so the data, the same
for a given seed.
"""

from __future__ import annotations

from collections.abc import Mapping, Sequence

import numpy as np

from peach.sensing.observe2d import observe_2d, sdf_targets_2d
from peach.sensing.observe3d import observe_3d
from peach.sensing.sdf3d import sdf_targets_3d

# stored when the simulation provides them (known loads, e.g. the beam's end force)
OPTIONAL_FIELDS = ("node_load",)


def sensed_record(
    sim: Mapping[str, np.ndarray],
    bodies: Sequence[tuple[np.ndarray, int]],
    cameras: Sequence,
    n_points: int,
    sdf_surface: np.ndarray,
    n_sdf_queries: int,
    box: tuple[np.ndarray, np.ndarray],
    near_sigma: float,
    rng: np.random.Generator,
    sdf_nodes: int | None = None,
) -> dict[str, np.ndarray]:
    """The trajectory record: ``sim``'s mesh fields plus point clouds and SDF targets.

    ``sim`` holds ``mesh_pos`` [T, N, D] (D = 2 or 3), ``cells``, ``node_type`` and optionally
    ``node_load``. ``bodies``: (boundary edges [E, 2] in 2D or triangles [F, 3] in 3D, label)
    per body, ray-cast together from ``cameras``. ``sdf_surface`` is the deformable object's
    boundary in the same form; ``sdf_nodes`` limits the SDF to the first nodes when other
    bodies' nodes follow the object's. ``box`` = (min, max) corners of the SDF query box.
    """
    pos = np.asarray(sim["mesh_pos"], dtype=np.float64)
    dim = pos.shape[-1]
    if dim not in (2, 3):
        raise ValueError(f"sim['mesh_pos'] must be [T, N, 2] or [T, N, 3], got {pos.shape}")
    observe, sdf_targets = (
        (observe_2d, sdf_targets_2d) if dim == 2 else (observe_3d, sdf_targets_3d)
    )
    pc_pos, pc_type, pc_frames = observe(pos, bodies, list(cameras), n_points, every=2, rng=rng)
    obj_pos = pos if sdf_nodes is None else pos[:, :sdf_nodes]
    sdf_query, sdf_value = sdf_targets(
        obj_pos, sdf_surface, pc_frames, n_sdf_queries, box[0], box[1], near_sigma, rng
    )
    record = {k: sim[k] for k in ("mesh_pos", "cells", "node_type")}
    record.update({k: sim[k] for k in OPTIONAL_FIELDS if k in sim})
    record.update(
        pc_pos=pc_pos,
        pc_type=pc_type,
        pc_frames=pc_frames,
        sdf_query=sdf_query,
        sdf_value=sdf_value,
    )
    return record
