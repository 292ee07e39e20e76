"""Pure-PyTorch graph primitives on a flattened batch (no torch-scatter).

The batch of B graphs with N (padded) nodes each is flattened to M = B * N nodes; node ``n``
of sample ``b`` gets the global index ``b * N + n``.  Feature tensors keep the node (or edge)
axis first, e.g. [M, T, F] and [E, T, F], so that gathers and scatters move whole contiguous
[T, F] slabs.
"""

from __future__ import annotations

from dataclasses import dataclass

import torch
import torch.nn.functional as F
from torch import Tensor


@dataclass(frozen=True)
class FlatGraph:
    """The real (unmasked) directed edges of a batch, as global node indices."""

    src: Tensor  # [E'] long, sender of every kept edge
    dst: Tensor  # [E'] long, receiver of every kept edge
    kept: Tensor  # [E'] long, position of each kept edge in the flattened [B * E] edge list
    num_nodes: int  # M = B * N
    inv_in_degree: Tensor  # [M] 1 / (number of kept incoming edges), 0 for nodes with none
    pair_index: Tensor  # [E', 2] long: (src, dst + M), rows into a stacked [2M, ...] table

    @property
    def num_edges(self) -> int:
        return self.src.numel()


def flatten_graph(edges: Tensor, edge_mask: Tensor, node_mask: Tensor) -> FlatGraph:
    """``edges`` [B, 2, E] (sender, receiver), ``edge_mask`` [B, E], ``node_mask`` [B, N].

    An edge is kept when it is marked real and both its ends are real nodes, so that padding
    contributes nothing anywhere downstream.  Indices of dropped edges are never used.
    """
    B, _, E = edges.shape
    N = node_mask.shape[1]
    offset = (torch.arange(B, device=edges.device) * N)[:, None]  # [B, 1]
    kept = edge_mask.reshape(-1).nonzero().squeeze(1)  # [E'] into the flat [B * E] list
    src = (edges[:, 0] + offset).reshape(-1)[kept]
    dst = (edges[:, 1] + offset).reshape(-1)[kept]
    flat_nodes = node_mask.reshape(-1)
    ok = flat_nodes[src] & flat_nodes[dst]
    if not bool(ok.all()):
        kept, src, dst = kept[ok], src[ok], dst[ok]
    M = B * N
    deg = torch.zeros(M, device=edges.device).index_add_(
        0, dst, torch.ones_like(dst, dtype=torch.float)
    )
    inv = torch.where(deg > 0, 1.0 / deg.clamp_min(1.0), torch.zeros_like(deg))
    pair = torch.stack([src, dst + M], dim=1)
    return FlatGraph(src=src, dst=dst, kept=kept, num_nodes=M, inv_in_degree=inv, pair_index=pair)


def gather(x: Tensor, index: Tensor) -> Tensor:
    """Rows of ``x`` [M, ...] at ``index`` [E] -> [E, ...] (backward is an index_add)."""
    return x.index_select(0, index)


def gather_pair_sum(x_src: Tensor, x_dst: Tensor, graph: FlatGraph) -> Tensor:
    """``x_src[src] + x_dst[dst]`` for every edge: [M, *F] twice -> [E', *F], in one fused pass.

    Uses ``embedding_bag`` (mode "sum") over the stacked [2M, prod(F)] table, which writes the
    [E', F] result once and scatters its gradient once, instead of two gathers and an add.
    """
    feat = x_src.shape[1:]
    table = torch.cat([x_src, x_dst], dim=0).reshape(2 * graph.num_nodes, -1)
    out = F.embedding_bag(graph.pair_index, table, mode="sum")
    return out.view(graph.num_edges, *feat)


def scatter_sum(
    values: Tensor, index: Tensor, num_nodes: int, mask: Tensor | None = None
) -> Tensor:
    """Sum of ``values`` [E, ...] into ``num_nodes`` rows by ``index`` [E]; ``mask`` [E] drops rows."""
    if mask is not None:
        values = values * mask.to(values.dtype).view(-1, *([1] * (values.dim() - 1)))
    out = values.new_zeros((num_nodes, *values.shape[1:]))
    return out.index_add_(0, index, values)


def scatter_mean(
    values: Tensor,
    index: Tensor,
    num_nodes: int,
    mask: Tensor | None = None,
    inv_count: Tensor | None = None,
) -> Tensor:
    """Mean of ``values`` [E, ...] per receiving row; rows without (unmasked) entries get 0.

    ``inv_count`` [num_nodes] (1 / number of unmasked entries per row) may be passed when it is
    already known, e.g. ``FlatGraph.inv_in_degree`` reused by every message-passing block.
    """
    total = scatter_sum(values, index, num_nodes, mask)
    if inv_count is None:
        w = torch.ones(index.shape[0], device=values.device, dtype=values.dtype)
        count = scatter_sum(w, index, num_nodes, mask)
        inv_count = torch.where(count > 0, 1.0 / count.clamp_min(1.0), torch.zeros_like(count))
    return total * inv_count.to(values.dtype).view(-1, *([1] * (values.dim() - 1)))
