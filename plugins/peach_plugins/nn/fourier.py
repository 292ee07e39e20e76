"""Fourier features with geometrically spaced wavelengths (PEACH paper, method section).

For every input coordinate x and band k = 1..L

    gamma_k(x) = [sin(2 pi x / lambda_k), cos(2 pi x / lambda_k)],
    lambda_k   = lambda_max * (lambda_min / lambda_max) ** ((k - 1) / (L - 1)),

so lambda_1 = lambda_max (coarsest) and lambda_L = lambda_min (finest); for L = 1 the single
band has lambda_max.  Output layout, per input coordinate f (slowest) then band k then
(sin, cos) (fastest): ``[..., F] -> [..., F * 2L]`` with entry ``f * 2L + 2(k-1) + {0: sin,
1: cos}``.
"""

from __future__ import annotations

import math

import torch
from torch import Tensor, nn


def geometric_wavelengths(n_frequencies: int, lambda_min: float, lambda_max: float) -> Tensor:
    """The L wavelengths ``lambda_1 = lambda_max ... lambda_L = lambda_min`` (float64)."""
    if n_frequencies < 1:
        raise ValueError(f"n_frequencies must be >= 1, got {n_frequencies}")
    if not 0 < lambda_min <= lambda_max:
        raise ValueError(f"need 0 < lambda_min <= lambda_max, got {lambda_min}, {lambda_max}")
    if n_frequencies == 1:
        return torch.tensor([float(lambda_max)], dtype=torch.float64)
    e = torch.arange(n_frequencies, dtype=torch.float64) / (n_frequencies - 1)
    return lambda_max * (lambda_min / lambda_max) ** e


def fourier_features(x: Tensor, wavelengths: Tensor) -> Tensor:
    """``x [..., F]``, ``wavelengths [L]`` -> ``[..., F * 2L]`` (layout in the module doc)."""
    omega = (2.0 * math.pi / wavelengths).to(device=x.device, dtype=x.dtype)  # [L]
    arg = x.unsqueeze(-1) * omega  # [..., F, L]
    out = torch.stack([torch.sin(arg), torch.cos(arg)], dim=-1)  # [..., F, L, 2]
    return out.flatten(-3)


class FourierFeatures(nn.Module):
    """``gamma`` applied to each of ``in_dim`` coordinates: ``[..., in_dim] -> [..., out_dim]``."""

    def __init__(
        self, in_dim: int, n_frequencies: int = 8, lambda_min: float = 0.02, lambda_max: float = 4.0
    ) -> None:
        super().__init__()
        self.in_dim = in_dim
        self.n_frequencies = n_frequencies
        self.out_dim = in_dim * 2 * n_frequencies
        wl = geometric_wavelengths(n_frequencies, lambda_min, lambda_max)
        # float64, so that float64 inputs get exact phases; cast to the input dtype in forward
        self.register_buffer("wavelengths", wl, persistent=False)

    def forward(self, x: Tensor) -> Tensor:
        if x.shape[-1] != self.in_dim:
            raise ValueError(f"expected {self.in_dim} coordinates, got shape {tuple(x.shape)}")
        return fourier_features(x, self.wavelengths)

    def extra_repr(self) -> str:
        wl = self.wavelengths
        return f"in_dim={self.in_dim}, L={self.n_frequencies}, lambda=[{wl[-1]:.3g}, {wl[0]:.3g}]"
