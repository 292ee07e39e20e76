"""A small MLP builder shared by the plugins."""

from __future__ import annotations

from collections.abc import Callable, Sequence

from torch import nn

_ACTIVATIONS: dict[str, Callable[[], nn.Module]] = {
    "relu": nn.ReLU,
    "gelu": nn.GELU,
    "leaky_relu": nn.LeakyReLU,
    "silu": nn.SiLU,
    "elu": nn.ELU,
    "tanh": nn.Tanh,
}


def make_activation(activation: str | Callable[[], nn.Module]) -> nn.Module:
    """A fresh activation module from a name (``relu``, ``gelu``, ``leaky_relu``, ``silu``,
    ``elu``, ``tanh``) or from a zero-argument factory such as ``nn.ReLU``."""
    if isinstance(activation, str):
        try:
            return _ACTIVATIONS[activation.lower()]()
        except KeyError:
            raise ValueError(
                f"unknown activation {activation!r}; available: {', '.join(_ACTIVATIONS)}"
            ) from None
    return activation()


def mlp(
    in_dim: int,
    out_dim: int,
    hidden: Sequence[int] | int = (128,),
    activation: str | Callable[[], nn.Module] = "gelu",
    layer_norm: bool = False,
    final_activation: bool = False,
) -> nn.Sequential:
    """``Linear -> act`` for each hidden width, then ``Linear(out_dim)``.

    ``hidden`` may be an int (one hidden layer) or a sequence (empty: a single Linear).
    ``final_activation`` adds an activation after the output layer, ``layer_norm`` a LayerNorm
    on the output (after the final activation if both are set).
    """
    widths = [hidden] if isinstance(hidden, int) else [int(h) for h in hidden]
    layers: list[nn.Module] = []
    d = in_dim
    for h in widths:
        layers += [nn.Linear(d, h), make_activation(activation)]
        d = h
    layers.append(nn.Linear(d, out_dim))
    if final_activation:
        layers.append(make_activation(activation))
    if layer_norm:
        layers.append(nn.LayerNorm(out_dim))
    return nn.Sequential(*layers)
