"""Input encoders: per-frame node and edge features -> one Linear each to the latent width.

The input features split into groups that vary over different axes (per node, per frame, per
node and frame).  ``SplitLinear`` applies one Linear over their concatenation group by group
and broadcasts the sums, which is the same function without materialising the concatenated
[M, T, F_in] / [E, T, F_in] tensors.
"""

from __future__ import annotations

import torch
import torch.nn.functional as F
from torch import Tensor, nn

from peach_plugins.nn.normalizer import OnlineNormalizer
from peach_plugins.simulators.mango.graph_ops import FlatGraph, gather
from peach_plugins.simulators.mango.time_patch import TimePatchMerge


class SplitLinear(nn.Module):
    """``nn.Linear(sum(sizes), out)`` applied to named column groups of its input.

    ``project(name, x)`` is the group's contribution (no bias), ``lookup(name, idx)`` the
    contribution of a one-hot group given its class indices.  Groups of size 0 are allowed and
    contribute nothing.
    """

    def __init__(self, sizes: dict[str, int], out_features: int) -> None:
        super().__init__()
        self.slices: dict[str, slice] = {}
        start = 0
        for name, size in sizes.items():
            self.slices[name] = slice(start, start + size)
            start += size
        self.linear = nn.Linear(start, out_features)

    @property
    def bias(self) -> Tensor:
        return self.linear.bias

    def weight(self, name: str) -> Tensor:
        return self.linear.weight[:, self.slices[name]]  # [out, size]

    def project(self, name: str, x: Tensor) -> Tensor:
        return F.linear(x, self.weight(name))

    def lookup(self, name: str, index: Tensor) -> Tensor:
        return self.weight(name).t()[index]

    def forward(self, x: Tensor) -> Tensor:  # the plain Linear on the full concatenation
        return self.linear(x)


class NodeEncoder(nn.Module):
    """[type one-hot, latent, velocity, load, time embedding] -> [M, T, W]."""

    def __init__(
        self,
        n_node_types: int,
        latent_dim: int,
        dim: int,
        has_load: bool,
        time_dim: int,
        width: int,
    ) -> None:
        super().__init__()
        self.n_node_types = n_node_types
        self.latent_dim = latent_dim
        self.has_load = has_load
        dyn = dim * (2 if has_load else 1)
        self.linear = SplitLinear(
            {"type": n_node_types, "latent": latent_dim, "dyn": dyn, "time": time_dim}, width
        )

    def forward(
        self,
        node_type: Tensor,  # [B, N] long
        latent: Tensor | None,  # [B, L]
        velocity: Tensor,  # [M, T, D]
        load: Tensor | None,  # [M, T, D]
        temb: Tensor,  # [T, time_dim]
        patch: TimePatchMerge | None = None,
    ) -> Tensor:
        """[M, T, W]; with ``patch``, that merge applied: [M, T', W]."""
        B, N = node_type.shape
        if bool(((node_type < 0) | (node_type >= self.n_node_types)).any()):
            raise ValueError(f"node_type outside [0, {self.n_node_types})")
        static = self.linear.lookup("type", node_type)  # [B, N, W]
        if self.latent_dim > 0:
            static = static + self.linear.project("latent", latent)[:, None]
        static = (static + self.linear.bias).reshape(B * N, -1)
        dyn = velocity if load is None else torch.cat([velocity, load], dim=-1)
        frame = self.linear.project("time", temb)  # [T, W]
        if patch is not None:
            return patch.merge_linear(dyn, self.linear.weight("dyn"), frame, static)
        return self.linear.project("dyn", dyn) + frame + static[:, None]


class EdgeEncoder(nn.Module):
    """[type one-hot (2), rel. pos at t=0, its norm, current rel. pos, its norm, time emb.] -> [E, T, W].

    Relative positions are ``x_src - x_dst`` of the input trajectory (x0 for the deformable
    nodes, the known path for colliders).  The t=0 part is static per edge and computed once.
    """

    N_EDGE_TYPES = 2

    def __init__(self, dim: int, time_dim: int, width: int) -> None:
        super().__init__()
        self.linear = SplitLinear(
            {"type": self.N_EDGE_TYPES, "rel0": dim + 1, "rel": dim + 1, "time": time_dim}, width
        )

    def forward(
        self,
        traj: Tensor,
        edge_type: Tensor,
        graph: FlatGraph,
        temb: Tensor,
        normalizer: OnlineNormalizer | None = None,
        fit: bool = False,
        patch: TimePatchMerge | None = None,
    ) -> Tensor:
        """``traj`` [M, T, D] input trajectory, ``edge_type`` [E'] of the kept edges -> [E, T, W]
        (with ``patch``, that merge applied: [E, T', W]); ``normalizer`` standardises the
        [E, T, D + 1] relative positions and norms before the Linear, after taking them into
        its statistics when ``fit``."""
        if bool(((edge_type < 0) | (edge_type >= self.N_EDGE_TYPES)).any()):
            raise ValueError(f"edge_type outside [0, {self.N_EDGE_TYPES})")
        rel = gather(traj, graph.src) - gather(traj, graph.dst)  # [E, T, D]
        rel = torch.cat([rel, rel.norm(dim=-1, keepdim=True)], dim=-1)  # [E, T, D + 1]
        if normalizer is not None:
            if fit:
                normalizer.update(rel)
            rel = normalizer(rel)
        static = self.linear.lookup("type", edge_type) + self.linear.project("rel0", rel[:, 0])
        static = static + self.linear.bias  # [E, W]
        frame = self.linear.project("time", temb)  # [T, W]
        if patch is not None:
            return patch.merge_linear(rel, self.linear.weight("rel"), frame, static)
        return self.linear.project("rel", rel) + frame + static[:, None]
