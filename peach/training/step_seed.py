"""Random draws that are a function of (seed, step), so that a resumed run repeats them.

Augmentation, SDF query subsets and MeshGraphNets' training noise draw from the global
generators inside ``training_step``.  Reseeding those generators before every step from
``(seed, global_step)`` makes each step's draws independent of what ran before it (a
validation pass, a restart, the DataLoader's own seed draw), so nothing but the step counter
has to be restored on resume; third-party plugins drawing from the global generators get the
same guarantee.
"""

from __future__ import annotations

import random

import numpy as np
import torch
from lightning.pytorch.callbacks import Callback


def step_seed(seed: int, step: int, rank: int = 0) -> int:
    """A 63-bit seed for optimiser step ``step`` of a run seeded ``seed``; data-parallel
    process ``rank`` > 0 gets its own stream (its share of the batch needs other draws)."""
    key = [int(seed) & 0xFFFFFFFF, 0x5EED, int(step)] + ([int(rank)] if rank else [])
    state = np.random.SeedSequence(key).generate_state(2)
    return int((int(state[0]) << 31) ^ int(state[1])) & ((1 << 63) - 1)


def seed_step(seed: int, step: int, rank: int = 0) -> None:
    s = step_seed(seed, step, rank)
    torch.manual_seed(s)
    np.random.seed(s & 0xFFFFFFFF)
    random.seed(s)


class StepSeed(Callback):
    """Reseeds torch, numpy and Python's generators at the start of every training batch."""

    def __init__(self, seed: int) -> None:
        self.seed = int(seed)

    def on_train_batch_start(self, trainer, pl_module, batch, batch_idx) -> None:
        seed_step(self.seed, trainer.global_step, trainer.global_rank)
