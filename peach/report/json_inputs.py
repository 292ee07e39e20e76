"""What the report's extra JSON inputs (``--bench``, ``--tto``) share: finding the files and
reading their numbers."""

from __future__ import annotations

import math
from pathlib import Path


def json_files(paths, option: str) -> list[Path]:
    """The JSON files named by ``paths`` (files, or folders searched recursively);
    FileNotFoundError naming ``option`` for a path that does not exist."""
    out = []
    for p in map(Path, paths):
        if p.is_dir():
            out += sorted(p.rglob("*.json"))
        elif p.exists():
            out.append(p)
        else:
            raise FileNotFoundError(f"{option} {p}: no such file or folder")
    return out


def non_negative(x) -> float | None:
    """``x`` as a float when it is a finite number >= 0, else None."""
    return float(x) if isinstance(x, int | float) and math.isfinite(x) and x >= 0 else None
