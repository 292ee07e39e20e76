"""Building blocks of the MaNGO simulator: MLPs, the temporal conv block, the message-passing block.

Node features are [M, T, W] (M = flattened batch nodes), edge features [E, T, W].
"""

from __future__ import annotations

import torch
import torch.nn.functional as F
from torch import Tensor, nn

from peach_plugins.simulators.mango.graph_ops import FlatGraph, gather_pair_sum, scatter_mean

_ACTIVATIONS = {
    "leaky_relu": nn.LeakyReLU,
    "relu": nn.ReLU,
    "gelu": nn.GELU,
    "silu": nn.SiLU,
    "tanh": nn.Tanh,
}


def make_activation(name: str, inplace: bool = False) -> nn.Module:
    """An activation module; ``inplace`` is honoured where autograd allows it (ReLU family)."""
    if name not in _ACTIVATIONS:
        raise ValueError(f"unknown activation {name!r}; choose one of {sorted(_ACTIVATIONS)}")
    if name in ("leaky_relu", "relu"):
        return _ACTIVATIONS[name](inplace=inplace)
    return _ACTIVATIONS[name]()


def mlp_tail(width: int, out_dim: int, n_layers: int, activation: str) -> nn.Sequential:
    """Everything after the first Linear of an ``n_layers``-Linear MLP: (act, Linear) repeated.

    The hidden width is ``width``; the last Linear maps to ``out_dim``.  ``n_layers == 1`` gives an
    empty tail (the MLP is its first Linear alone).  Every activation follows a Linear, whose
    output autograd does not keep, so ReLU-type activations run in place.
    """
    layers: list[nn.Module] = []
    for i in range(n_layers - 1):
        layers += [
            make_activation(activation, inplace=True),
            nn.Linear(width, out_dim if i == n_layers - 2 else width),
        ]
    return nn.Sequential(*layers)


def block_tail(width: int, mlp_layers: int, activation: str) -> nn.Sequential:
    """What follows the first Linear of a message-passing MLP: the activation alone for one
    layer (MaNGO's MLP without hidden layers), else ``mlp_tail``.  The Linear's output is not
    kept by autograd, so the activation may run in place."""
    if mlp_layers == 1:
        return nn.Sequential(make_activation(activation, inplace=True))
    return mlp_tail(width, width, mlp_layers, activation)


class MLP(nn.Module):
    """``n_layers`` Linear layers (hidden width ``hidden``) with activations between them."""

    def __init__(
        self, in_dim: int, hidden: int, out_dim: int, n_layers: int, activation: str
    ) -> None:
        super().__init__()
        if n_layers < 1:
            raise ValueError("an MLP needs at least one layer")
        self.first = nn.Linear(in_dim, out_dim if n_layers == 1 else hidden)
        self.tail = mlp_tail(hidden, out_dim, n_layers, activation)

    def forward(self, x: Tensor) -> Tensor:
        return self.tail(self.first(x))


class TemporalConvBlock(nn.Module):
    """Per-node 1D convolution over time with a residual: ``h + act(conv_t(h))``.

    Zero padding of ``kernel_size // 2`` frames on both ends keeps T; nodes never mix.
    """

    def __init__(self, width: int, kernel_size: int = 7, activation: str = "leaky_relu") -> None:
        super().__init__()
        if kernel_size % 2 != 1:
            raise ValueError(f"kernel_size must be odd to keep T, got {kernel_size}")
        self.conv = nn.Conv1d(width, width, kernel_size, padding=kernel_size // 2)
        self.act = make_activation(activation)

    def forward(self, h: Tensor) -> Tensor:  # [M, T, W]
        y = self.conv(h.transpose(1, 2)).transpose(1, 2)
        return h + self.act(y)


class MessagePassingBlock(nn.Module):
    """``e' = LN(MLP_e([e, h_src, h_dst])) + e``;  ``h' = LN(MLP_v([h, mean_in(e')])) + h``.

    ``mlp_layers == 1`` makes each MLP one Linear followed by the activation, as in the public
    MaNGO code's default (``use_hidden_layers: False``); more layers add (act, Linear) pairs
    of hidden width ``width`` and end on a Linear.
    The first Linear of each MLP acts on a concatenation; it is applied piecewise instead (the
    same function): the sender/receiver parts are projected on the M nodes before the gather,
    not on the E >> M edges after it, and no [E, T, 3W] concatenation is built.
    """

    def __init__(self, width: int, mlp_layers: int = 2, activation: str = "leaky_relu") -> None:
        super().__init__()
        if mlp_layers < 1:
            raise ValueError("mlp_layers must be >= 1")
        self.width = width
        self.edge_in = nn.Linear(3 * width, width)  # acts on [e, h_src, h_dst]
        self.edge_tail = block_tail(width, mlp_layers, activation)
        self.edge_norm = nn.LayerNorm(width)
        self.node_in = nn.Linear(2 * width, width)  # acts on [h, mean incoming e']
        self.node_tail = block_tail(width, mlp_layers, activation)
        self.node_norm = nn.LayerNorm(width)

    def forward(self, h: Tensor, e: Tensor, graph: FlatGraph) -> tuple[Tensor, Tensor]:
        W = self.width
        w_e, w_src, w_dst = self.edge_in.weight.split(W, dim=1)
        # [e, h_src, h_dst] @ W^T = e @ W_e^T + (h @ W_src^T)[src] + (h @ W_dst^T)[dst]
        pair = gather_pair_sum(F.linear(h, w_src, self.edge_in.bias), F.linear(h, w_dst), graph)
        # the gather's sum is the product's addend: one pass over [E' * T, W], not two
        z = torch.addmm(pair.view(-1, W), e.reshape(-1, W), w_e.t())  # [E' * T, W]
        # residual added in place: LayerNorm's backward does not need its output
        e = self.edge_norm(self.edge_tail(z)).add_(e.reshape(-1, W)).view_as(e)

        agg = scatter_mean(e, graph.dst, graph.num_nodes, inv_count=graph.inv_in_degree)
        w_h, w_agg = self.node_in.weight.split(W, dim=1)
        y = torch.addmm(self.node_in.bias, h.reshape(-1, W), w_h.t())
        y = torch.addmm(y, agg.reshape(-1, W), w_agg.t())  # [M * T, W]; autocast-safe
        h = self.node_norm(self.node_tail(y)).add_(h.reshape(-1, W)).view_as(h)
        return h, e


class MangoBlock(nn.Module):
    """One MaNGO layer: temporal conv per node, then one round of message passing."""

    def __init__(self, width: int, kernel_size: int, mlp_layers: int, activation: str) -> None:
        super().__init__()
        self.temporal = TemporalConvBlock(width, kernel_size, activation)
        self.spatial = MessagePassingBlock(width, mlp_layers, activation)

    def forward(self, h: Tensor, e: Tensor, graph: FlatGraph) -> tuple[Tensor, Tensor]:
        return self.spatial(self.temporal(h), e, graph)
