"""Temporal patching: ``p`` consecutive frames share one latent frame inside the blocks.

The message-passing blocks cost in proportion to the number of frames they carry.  A
displacement trajectory is smooth over a few frames, so the blocks can work on T / p latent
frames while the input and the output keep every frame: the encoders' per-frame features of
``p`` frames are concatenated and mixed by one Linear into a latent frame, and the decoder
emits ``p`` frames of displacement from each latent frame (like ViT's patches, over time).
``p = 1`` is the plain MaNGO layout and adds no parameters.

The encoders are linear in their per-frame inputs and the merge is linear too, so
``TimePatchMerge.merge_linear`` folds the two into one map on the raw inputs: the encoded
[E, T, W] per-frame tensor (and its gradient) is never built.  That is the same function
with the same parameters; on a Deforming-Block-sized batch (width 48 x 8 blocks, one thread)
it takes ~10 % off the simulator's forward+backward at p = 4 and ~40 % at p = 8, against
merging after the per-frame encoders.
"""

from __future__ import annotations

import torch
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
        return self.mix(self.frames(x))  # R may be 0 (a graph without edges)

    def frames(self, x: Tensor) -> Tensor:
        """[R, T, F] -> [R, ceil(T / p), p * F]: each patch's frames side by side."""
        R, T, Fi = x.shape
        n = n_patches(T, self.patch)
        pad = n * self.patch - T
        if pad:  # repeat the last frame
            x = torch.cat([x, x[:, -1:].expand(R, pad, Fi)], dim=1)
        return x.reshape(R, n, self.patch * Fi)

    def merge_linear(self, x: Tensor, weight: Tensor, frame: Tensor, static: Tensor) -> Tensor:
        """``self(F.linear(x, weight) + frame + static[:, None])`` without the per-frame tensor.

        ``x`` [R, T, F] per-frame inputs, ``weight`` [W, F] their Linear, ``frame`` [T, W] a
        term shared by all rows, ``static`` [R, W] a term shared by all frames -> [R, T', W].
        """
        if self.mix is None:
            return F.linear(x, weight) + frame + static[:, None]
        W, p = self.mix.out_features, self.patch
        mix = self.mix.weight.view(W, p, -1)  # [W, p, W_in]: one block per frame of a patch
        folded = torch.einsum("okw,wf->okf", mix, weight).reshape(W, -1)  # [W, p * F]
        out = F.linear(self.frames(x), folded)  # [R, T', W]
        out = out + self(frame[None])[0]  # [T', W], with the merge's bias
        return out + F.linear(static, mix.sum(1))[:, None]


def unpatch(y: Tensor, n_frames: int, patch: int) -> Tensor:
    """Decoder output [R, T', p * D] -> [R, n_frames, D] (the padded frames are dropped)."""
    R, Tp, PD = y.shape
    return y.reshape(R, Tp * patch, PD // patch)[:, :n_frames]
