"""Serve large tensors from the reused heap instead of fresh ``mmap`` pages (glibc only).

glibc's malloc hands every request above its mmap threshold (at most 32 MB on 64-bit) its
own ``mmap`` region and unmaps it on free, so each new large tensor starts on untouched
pages: the kernel zero-fills every 4 KB page at its first write. A batched rollout allocates
tens of such tensors per block (edge features of 10-40 MB), and those page faults cost more
than the arithmetic (``docs/results/speed.md``). With mmap off and a high trim threshold,
freed blocks stay in the heap and the next tensor of the same size reuses warm pages. The
peak memory stays the same; freed memory is kept by the process instead of returned.

``peach-train``, ``peach-simulate`` and ``peach-bench`` call it; ``PEACH_HEAP=system`` leaves malloc
as it is.
"""

from __future__ import annotations

import ctypes
import ctypes.util
import os

_M_TRIM_THRESHOLD = -1
_M_MMAP_MAX = -4
_TRIM = 2**31 - 1  # (an int) trim the heap's top only past 2 GB free


def reuse_freed_memory() -> bool:
    """Configure glibc's malloc as described above; False where that is not possible (not
    glibc, or ``PEACH_HEAP=system``)."""
    if os.environ.get("PEACH_HEAP", "reuse") == "system":
        return False
    name = ctypes.util.find_library("c")
    if name is None:
        return False
    try:
        libc = ctypes.CDLL(name)
        mallopt = libc.mallopt
    except (OSError, AttributeError):  # musl and others have no mallopt
        return False
    mallopt.argtypes, mallopt.restype = [ctypes.c_int, ctypes.c_int], ctypes.c_int
    return mallopt(_M_MMAP_MAX, 0) == 1 and mallopt(_M_TRIM_THRESHOLD, _TRIM) == 1
