"""Draw a simulation again when its solver gives up on a rare initial condition."""

from __future__ import annotations

from collections.abc import Callable
from typing import TypeVar

T = TypeVar("T")


def retry(
    draw: Callable[[], T],
    errors: type[BaseException] | tuple[type[BaseException], ...],
    attempts: int,
) -> T:
    """``draw()`` until it returns without raising one of ``errors``; at most ``attempts`` calls.

    ``draw`` takes its randomness from a generator it closes over, so each attempt is a new
    draw and a seed still fixes the result. The last attempt's error propagates.
    """
    if attempts < 1:
        raise ValueError(f"attempts must be >= 1, got {attempts}")
    for attempt in range(attempts):
        try:
            return draw()
        except errors:
            if attempt == attempts - 1:
                raise
    raise AssertionError("unreachable")
