"""Attention pooling: a learned query token attends over a set of tokens."""

from __future__ import annotations

import torch
from torch import Tensor, nn


class AttentionPool(nn.Module):
    """``[N, M, dim]`` tokens -> ``[N, out_dim]`` by multi-head attention from a learned query.

    ``key_padding_mask`` [N, M] bool follows PyTorch's convention: True marks a token to
    ignore.  A row whose tokens are all masked yields zeros (not NaN).
    """

    def __init__(
        self, dim: int, n_heads: int = 4, out_dim: int | None = None, dropout: float = 0.0
    ) -> None:
        super().__init__()
        self.query = nn.Parameter(torch.randn(1, 1, dim) * dim**-0.5)
        self.attn = nn.MultiheadAttention(dim, n_heads, dropout=dropout, batch_first=True)
        self.proj = nn.Linear(dim, out_dim) if out_dim is not None else nn.Identity()

    def forward(self, x: Tensor, key_padding_mask: Tensor | None = None) -> Tensor:
        q = self.query.expand(x.shape[0], 1, -1)
        empty = None
        if key_padding_mask is not None:
            key_padding_mask = key_padding_mask.bool()
            empty = key_padding_mask.all(dim=1)  # [N]
            # let empty rows attend to everything (finite), then zero them below
            key_padding_mask = key_padding_mask & ~empty[:, None]
        out, _ = self.attn(q, x, x, key_padding_mask=key_padding_mask, need_weights=False)
        out = self.proj(out.squeeze(1))
        if empty is not None:
            out = torch.where(empty[:, None], torch.zeros_like(out), out)
        return out
