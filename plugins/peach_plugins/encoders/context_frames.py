"""The real contexts' observed frames, subsampled to a CPU size: one helper for every point
encoder (PEACH, PSTNet, GNN), so the frame stride, the padding rule and the per-frame FPS are
the same in all of them."""

from __future__ import annotations

from collections.abc import Callable
from dataclasses import dataclass

import torch
from torch import Tensor

from peach.data.batch import ContextBatch
from peach.errors import DataError


@dataclass
class ContextFrames:
    """``pos [G, K', P', D]``, ``types [G, K', P']``, ``time [G, K']`` (normalised frame times,
    in ``pos``'s dtype), ``rows [G]``: where the G real contexts sit among the ``B * C``, and
    ``frames [K']``: which of the K observed frames were kept (``EncoderOutput.frames``)."""

    pos: Tensor
    types: Tensor
    time: Tensor
    rows: Tensor
    frames: Tensor


def real_context_frames(
    ctx: ContextBatch,
    dim: int,
    frame_stride: int = 1,
    points_per_frame: int | None = None,
    sample: Callable[[Tensor, int], Tensor] | None = None,
) -> ContextFrames:
    """Every ``frame_stride``-th observed frame of the contexts whose mask is True, and, where
    ``points_per_frame`` is below the cloud size, the points ``sample(frames [F, P, D], n)``
    picks per frame (an FPS: indices ``[F, n]``). Padded contexts are dropped, not encoded."""
    pos, typ, time, mask = ctx.pc_pos, ctx.pc_type, ctx.pc_time, ctx.mask
    if pos.dim() != 5 or pos.shape[-1] != dim:
        raise DataError(f"pc_pos must be [B, C, K, P, {dim}], got {tuple(pos.shape)}")
    if typ.shape != pos.shape[:-1] or time.shape != pos.shape[:3] or mask.shape != pos.shape[:2]:
        raise DataError(
            f"pc_type {tuple(typ.shape)} / pc_time {tuple(time.shape)} / mask "
            f"{tuple(mask.shape)} do not match pc_pos {tuple(pos.shape)}"
        )
    kept = torch.arange(0, pos.shape[2], frame_stride, device=pos.device)
    if frame_stride > 1:
        pos, typ, time = (
            pos[:, :, ::frame_stride],
            typ[:, :, ::frame_stride],
            time[:, :, ::frame_stride],
        )
    b, c, k, p, d = pos.shape
    rows = mask.reshape(-1).nonzero().squeeze(1)
    g = rows.numel()
    pos = pos.reshape(b * c, k, p, d).index_select(0, rows)
    typ = typ.reshape(b * c, k, p).index_select(0, rows)
    time = time.reshape(b * c, k).index_select(0, rows).to(pos.dtype)
    if points_per_frame is not None and points_per_frame < p and g > 0:
        if sample is None:
            raise ValueError("points_per_frame needs a sample function")
        # imported here: the peach encoder's package imports this module
        from peach_plugins.encoders.peach_encoder.patches import batched_gather

        frames = pos.reshape(g * k, p, d)
        sub = sample(frames, points_per_frame)  # [G*K', P']
        pos = batched_gather(frames, sub).reshape(g, k, points_per_frame, d)
        typ = batched_gather(typ.reshape(g * k, p), sub).reshape(g, k, points_per_frame)
    return ContextFrames(pos, typ, time, rows, kept)


def scatter_rows(x: Tensor, rows: Tensor, n: int) -> Tensor:
    """Rows ``x [G, ...]`` placed at ``rows`` of a zero tensor ``[n, ...]`` (differentiable):
    padded contexts get zeros."""
    if x.shape[0] == n:
        return x
    return x.new_zeros(n, *x.shape[1:]).index_copy(0, rows, x)
