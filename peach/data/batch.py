"""Typed batch containers passed between the data pipeline and the plugins.

Shapes (documented once, used everywhere):
  B tasks in the batch, C context trajectories per task (padded, see ``mask``),
  K observed frames, P points per cloud, Q SDF queries per frame, T mesh frames,
  N mesh nodes (padded, see ``node_mask``), E directed mesh edges (padded, see ``edge_mask``),
  D spatial dimension (2 or 3), A parameters per task.
All coordinates are normalised with the training split's statistics (``peach.data.normalize``);
times are normalised to [0, 1] over the trajectory.
"""

from __future__ import annotations

from dataclasses import dataclass, fields, replace

import torch
from torch import Tensor

from peach.data.format import PREDICTED_NODE_TYPES


class _Batch:
    def to(self, device: torch.device | str):
        def move(v):
            return v.to(device) if isinstance(v, Tensor | _Batch) else v

        return replace(self, **{f.name: move(getattr(self, f.name)) for f in fields(self)})


@dataclass
class ContextBatch(_Batch):
    """Observed context of each task."""

    pc_pos: Tensor  # [B, C, K, P, D] point clouds
    pc_type: Tensor  # [B, C, K, P] long: 0 object, 1 collider
    pc_time: Tensor  # [B, C, K] normalised time of each observed frame
    mask: Tensor  # [B, C] bool: True for a real context trajectory, False for padding
    sdf_query: Tensor | None = None  # [B, C, K, Q, D]
    sdf_value: Tensor | None = None  # [B, C, K, Q] signed distance (normalised units)
    mesh_pos: Tensor | None = None  # [B, C, T, N, D] privileged mesh context (MaNGO encoder)
    mesh_node_mask: Tensor | None = None  # [B, C, N] bool

    @property
    def size(self) -> int:
        return self.mask.shape[1]


@dataclass
class TargetBatch(_Batch):
    """The trajectory to predict from its initial state and known inputs."""

    mesh_pos: Tensor  # [B, T, N, D] ground truth; frame 0 is the known initial state
    node_type: Tensor  # [B, N] long: 0 free, 1 clamped, 2 scripted collider, 3 rigid body
    node_mask: Tensor  # [B, N] bool: True for a real node
    edges: Tensor  # [B, 2, E] long (sender, receiver), both directions of every mesh edge
    edge_mask: Tensor  # [B, E] bool
    edge_type: Tensor  # [B, E] long: 0 mesh edge, 1 collider-object proximity edge
    time: Tensor  # [T] normalised time of each frame
    node_load: Tensor | None = None  # [B, T, N, D] known external load (normalised)

    @property
    def predicted(self) -> Tensor:
        """[B, N] bool: nodes whose positions the simulator must predict (``PREDICTED_NODE_TYPES``)."""
        types = torch.as_tensor(PREDICTED_NODE_TYPES, device=self.node_type.device)
        return self.node_mask & torch.isin(self.node_type, types)


@dataclass
class TaskBatch(_Batch):
    context: ContextBatch
    target: TargetBatch
    params: Tensor  # [B, A] normalised physical parameters (to [-1, 1] over their range)
    task_id: Tensor  # [B] long: index of the task in its split
    # [B_t] long: the task (row of context/params) of each target row; None: target row b
    # belongs to task b.  Several targets per task share one encoding of its context.
    target_task: Tensor | None = None

    def target_latent(self, latent: Tensor | None) -> Tensor | None:
        """The task latent [B, L] repeated for the target rows -> [B_t, L]."""
        if latent is None or self.target_task is None:
            return latent
        return latent.index_select(0, self.target_task)
