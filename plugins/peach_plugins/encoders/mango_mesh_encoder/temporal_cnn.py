"""A 1D CNN over time for one node's trajectory, pooled to a single feature vector."""

from __future__ import annotations

from collections.abc import Callable, Sequence

from torch import Tensor, nn

from peach.errors import ConfigError
from peach_plugins.nn.mlp import make_activation


class TemporalCNN(nn.Module):
    """``[R, in_dim, T]`` -> ``[R, widths[-1]]``.

    ``len(widths)`` blocks ``Conv1d(kernel 3, padding 1) -> activation``; the first ``n_pool``
    of them end with ``MaxPool1d(2, ceil_mode=True)`` (so any T works: an odd length keeps its
    last frame, a length of 1 stays 1), then a global max over the remaining time steps.
    """

    def __init__(
        self,
        in_dim: int,
        widths: Sequence[int] = (32, 64, 64, 128),
        n_pool: int | None = None,
        activation: str | Callable[[], nn.Module] = "leaky_relu",
    ) -> None:
        super().__init__()
        widths = [int(w) for w in widths]
        if not widths or min(widths) < 1:
            raise ConfigError(f"cnn widths must be a non-empty list of positive ints, got {widths}")
        n_pool = len(widths) if n_pool is None else int(n_pool)
        if not 0 <= n_pool <= len(widths):
            raise ConfigError(f"n_pool must be in [0, {len(widths)}], got {n_pool}")
        layers: list[nn.Module] = []
        d = in_dim
        for i, w in enumerate(widths):
            layers += [nn.Conv1d(d, w, kernel_size=3, padding=1), make_activation(activation)]
            if i < n_pool:
                layers.append(nn.MaxPool1d(2, ceil_mode=True))
            d = w
        self.net = nn.Sequential(*layers)
        self.out_dim = d

    def forward(self, x: Tensor) -> Tensor:
        return self.net(x).amax(dim=-1)
