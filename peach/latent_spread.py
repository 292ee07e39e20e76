"""How much a method's task latents differ between tasks: the sign of an encoder that reads
its context at all (numpy only, so the report can compute it from a ``latents.npz``)."""

from __future__ import annotations

import numpy as np


def latent_spread(latents: np.ndarray) -> dict:
    """How much the task latents ``[tasks, d]`` differ between tasks: ``std`` (over tasks,
    mean over dimensions), ``rms`` (of all entries) and ``relative`` (std / rms). An encoder
    whose latent does not depend on its input (collapsed, or reading nothing of the
    material) has ``relative`` near 0; one that separates the tasks has it near 1."""
    x = np.asarray(latents, dtype=np.float64)
    std = float(x.std(axis=0).mean()) if len(x) > 1 else 0.0
    rms = float(np.sqrt((x**2).mean())) if x.size else 0.0
    return {"std": std, "rms": rms, "relative": std / rms if rms > 0 else 0.0}
