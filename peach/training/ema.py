"""Exponential moving average (EMA) of the weights for validation, checkpoints and test.

A small-batch run at a high learning rate wanders around its optimum; averaging the weights
over the last ~1 / (1 - decay) steps evaluates the centre of that wander instead of one point
on it.  Lightning's ``WeightAveraging`` swaps the average in for validation, writes it as the
checkpoint's ``state_dict`` (the raw weights go to ``current_model_state``, so a resumed run
continues from both) and leaves it in the model when training ends.
"""

from __future__ import annotations

from collections.abc import Callable, Sequence

import torch
from torch import Tensor

from peach.errors import ConfigError


def ema_update_fn(decay: float) -> Callable[[Sequence[Tensor], Sequence[Tensor], Tensor], None]:
    """In-place ``avg <- decay * avg + (1 - decay) * current`` for floating tensors; integer
    buffers (BatchNorm's ``num_batches_tracked``) are copied, as they cannot be averaged."""
    if not 0.0 < decay < 1.0:
        raise ConfigError(f"trainer.ema_decay must be in (0, 1) or null, got {decay}")
    weight = 1.0 - float(decay)

    @torch.no_grad()
    def update(avg: Sequence[Tensor], current: Sequence[Tensor], _n_averaged: Tensor) -> None:
        for a, c in zip(avg, current, strict=True):
            if a.is_floating_point():
                a.lerp_(c, weight)
            else:
                a.copy_(c)

    return update


def ema_callback(decay: float | None):
    """The Lightning callback averaging the weights with ``decay``; None when ``decay`` is."""
    if decay is None:
        return None
    from lightning.pytorch.callbacks import WeightAveraging

    return WeightAveraging(multi_avg_fn=ema_update_fn(float(decay)), use_buffers=True)
