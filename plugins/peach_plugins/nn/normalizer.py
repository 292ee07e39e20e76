"""Online feature normaliser in the style of MeshGraphNets.

Per-feature mean and standard deviation accumulated over the first ``max_steps`` training
updates, then frozen.  The statistics are registered buffers, so they travel with the
``state_dict`` (checkpoints, ``load_state_dict``) and with ``.to(device)``.  Under data
parallelism (``torch.distributed``) each update merges the rows of every process.
"""

from __future__ import annotations

import torch
import torch.distributed as dist
from torch import Tensor, nn


def _data_parallel() -> bool:
    return dist.is_available() and dist.is_initialized() and dist.get_world_size() > 1


def _global_moments(rows: Tensor) -> tuple[float, Tensor, Tensor]:
    """Row count, mean and sum of squared deviations [size] over every process's ``rows``
    [n, size], so that data-parallel processes keep identical statistics, those of the
    global batch (every process must call this at the same update)."""
    head = torch.cat([rows.new_tensor([rows.shape[0]]), rows.sum(0)])
    dist.all_reduce(head)
    n = float(head[0])
    if n == 0:
        return 0.0, head[1:], head[1:]
    mean = head[1:] / n
    m2 = (rows - mean).square().sum(0)
    dist.all_reduce(m2)
    return n, mean, m2


class OnlineNormalizer(nn.Module):
    """``(x - mean) / std`` over the last axis of size ``size``.

    ``update`` merges the statistics of a batch of rows into the running ones with the parallel
    (Chan et al.) form of Welford's algorithm, which stays accurate in float32 where a plain sum
    of squares would cancel catastrophically.  Before any update the normaliser is the identity
    (mean 0, std 1).  ``std`` is floored at ``eps`` so that a constant feature maps to 0.
    """

    def __init__(self, size: int, max_steps: int = 1000, eps: float = 1e-8) -> None:
        super().__init__()
        self.size = size
        self.max_steps = max_steps
        self.eps = eps
        self.register_buffer("count", torch.zeros(()))  # rows accumulated so far
        self.register_buffer("mean_", torch.zeros(size))
        self.register_buffer("m2", torch.zeros(size))  # sum of squared deviations
        self.register_buffer("steps", torch.zeros((), dtype=torch.long))  # updates so far

    @property
    def accumulating(self) -> bool:
        return int(self.steps) < self.max_steps

    @torch.no_grad()
    def update(self, x: Tensor, mask: Tensor | None = None) -> None:
        """Accumulate the rows of ``x`` [..., size] (those where ``mask`` [...] is True).

        Counts as one update step whether or not any row is selected; a no-op once
        ``max_steps`` updates have been made.
        """
        if not self.accumulating:
            return
        self.steps += 1
        rows = x.detach().reshape(-1, self.size)
        if mask is not None:
            rows = rows[mask.reshape(-1)]
        rows = rows.to(self.mean_.dtype)
        if _data_parallel():
            n_b, mean_b, m2_b = _global_moments(rows)
        else:
            n_b = rows.shape[0]
            if n_b == 0:
                return
            mean_b = rows.mean(0)
            m2_b = (rows - mean_b).square().sum(0)
        if n_b == 0:
            return
        n_a = self.count
        total = n_a + n_b
        delta = mean_b - self.mean_
        self.mean_ += delta * (n_b / total)
        self.m2 += m2_b + delta.square() * (n_a * n_b / total)
        self.count.copy_(total)

    @property
    def mean(self) -> Tensor:
        return self.mean_

    @property
    def std(self) -> Tensor:
        """Population standard deviation, floored at ``eps``; 1 before any update.

        Branch-free (no host sync), so calling it inside a GPU rollout loop is cheap.
        """
        std = (self.m2 / self.count.clamp_min(1.0)).sqrt().clamp_min(self.eps)
        return torch.where(self.count > 0, std, torch.ones_like(std))

    def forward(self, x: Tensor) -> Tensor:
        return (x - self.mean_.to(x.dtype)) / self.std.to(x.dtype)

    def inverse(self, y: Tensor) -> Tensor:
        return y * self.std.to(y.dtype) + self.mean_.to(y.dtype)

    def extra_repr(self) -> str:
        return f"size={self.size}, max_steps={self.max_steps}, eps={self.eps}"
