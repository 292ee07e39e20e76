"""A simulator's rollout through ``torch.compile`` (inference only).

On the CPU most of a small simulator's rollout time goes to memory-bound operations
(layer norms, activations, additions, layout copies) between the matrix products; the
inductor backend fuses them into generated C++ loops. Shapes are static
(``dynamic=False``): each new (batch, graph) size compiles once, which cost 4-45 s on a 2-core
CPU (``docs/results/speed.md``), so callers keep the batch size fixed (``Model.simulate``
pads the last batch).
"""

from __future__ import annotations

import logging
import shutil
from collections.abc import Callable

from peach.errors import ConfigError


def compiled_rollout(simulator) -> Callable:
    """``simulator.rollout`` compiled by inductor; the same arguments and results."""
    import torch

    if not any(shutil.which(cc) for cc in ("g++", "c++", "clang++")):
        raise ConfigError(
            "compile=true: torch.compile's CPU backend needs a C++ compiler (g++, c++ or "
            "clang++) on PATH; none was found"
        )
    # the graph's data-dependent edge selection breaks the graph; that is expected, not news
    torch._logging.set_logs(dynamo=logging.ERROR)
    return torch.compile(simulator.rollout, dynamic=False)
