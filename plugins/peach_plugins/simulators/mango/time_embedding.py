"""Fixed sinusoidal embedding of the normalised frame time."""

from __future__ import annotations

import math

import torch
from torch import Tensor, nn


class SinusoidalTimeEmbedding(nn.Module):
    """``time`` [T] in [0, 1] -> [T, dim]: ``[sin(w_k t), cos(w_k t)]`` for dim/2 frequencies.

    The angular frequencies are geometric between ``pi / 2`` (a quarter period over the whole
    trajectory, so early and late frames differ monotonically) and ``pi / 2 * (n_frames - 1)``
    (a quarter period per frame, well below the Nyquist rate of the frame spacing).  There are
    no parameters; the input Linear of the simulator learns what to do with it.
    """

    def __init__(self, dim: int = 32, n_frames: int = 52) -> None:
        super().__init__()
        if dim <= 0 or dim % 2:
            raise ValueError(f"time embedding dim must be a positive even number, got {dim}")
        self.dim = dim
        half = dim // 2
        top = math.log(max(n_frames - 1, 2))
        freqs = (math.pi / 2) * torch.exp(torch.linspace(0.0, top, half))
        self.register_buffer("freqs", freqs, persistent=False)

    def forward(self, time: Tensor) -> Tensor:
        angles = time.to(self.freqs.dtype)[:, None] * self.freqs  # [T, dim/2]
        return torch.cat([angles.sin(), angles.cos()], dim=-1)
