"""Temporal patching: ``p`` consecutive frames share one latent frame inside the blocks.

The message-passing blocks cost in proportion to the number of frames they carry.  A
displacement trajectory is smooth over a few frames, so the blocks can work on T / p latent
frames while the input and the output keep every frame: the encoders' per-frame features of
``p`` frames are concatenated and mixed by one Linear into a latent frame, and the decoder
emits ``p`` frames of displacement from each latent frame (like ViT's patches, over time).
``p = 1`` is the plain MaNGO layout and adds no parameters.
"""

from __future__ import annotations

import torch.nn.functional as F
from torch import Tensor, nn


def n_patches(n_frames: int, patch: int) -> int:
    """Latent frames for ``n_frames`` (the last patch is padded by repeating the last frame)."""
    return -(-n_frames // patch)


class TimePatchMerge(nn.Module):
    """[R, T, W] per-frame features -> [R, ceil(T / p), W] latent frames (identity for p = 1)."""

    def __init__(self, width: int, patch: int) -> None:
        super().__init__()
        if patch < 1:
            raise ValueError(f"time_patch must be >= 1, got {patch}")
        self.patch = patch
        self.mix = nn.Linear(patch * width, width) if patch > 1 else None

    def forward(self, x: Tensor) -> Tensor:  # [R, T, W]
        if self.mix is None:
            return x
        R, T, W = x.shape
        n = n_patches(T, self.patch)
        pad = n * self.patch - T
        if pad:
            x = F.pad(x.transpose(1, 2), (0, pad), mode="replicate").transpose(1, 2)
        return self.mix(x.reshape(R, n, self.patch * W))  # R may be 0 (a graph without edges)


def unpatch(y: Tensor, n_frames: int, patch: int) -> Tensor:
    """Decoder output [R, T', p * D] -> [R, n_frames, D] (the padded frames are dropped)."""
    R, Tp, PD = y.shape
    return y.reshape(R, Tp * patch, PD // patch)[:, :n_frames]
