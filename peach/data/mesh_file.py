"""Reading one triangle mesh with meshio, with errors that name the file: shared by the
dataset importer (one file per frame) and ``peach-simulate`` (initial states)."""

from __future__ import annotations

from collections.abc import Iterator
from contextlib import contextmanager
from pathlib import Path

import numpy as np

from peach.errors import DataError


@contextmanager
def meshio_errors(path: Path, where: str) -> Iterator[None]:
    """Turn whatever meshio raises while reading ``path`` into a ``DataError`` naming
    ``where``."""
    try:
        yield
    except DataError:
        raise
    except (Exception, SystemExit) as exc:  # meshio exits on some unreadable files
        why = f"not a {path.suffix} file it reads" if isinstance(exc, SystemExit) else exc
        raise DataError(f"{where}: meshio cannot read it ({why})") from None


def read_mesh(path: Path, where: str):
    """``meshio.read(path)``; a file meshio cannot read raises ``DataError`` naming ``where``."""
    import meshio

    with meshio_errors(path, where):
        return meshio.read(path)


def triangles(cell_blocks, where: str) -> np.ndarray:
    """The triangle cells of meshio cell blocks as one ``[F, 3]`` int32 array."""
    tri = [c.data for c in cell_blocks if c.type == "triangle"]
    if not tri:
        raise DataError(f"{where}: holds no triangle cells")
    return np.concatenate(tri).astype(np.int32)


def points_in_dim(points: np.ndarray, dim: int, where: str) -> np.ndarray:
    """``points [..., 2 or 3]`` as ``[..., dim]``: a 2D scene's points must lie in z = 0."""
    if dim == 2:
        if points.shape[-1] == 3 and np.abs(points[..., 2]).max() > 0:
            raise DataError(f"{where}: a 2D scene needs its points in the z = 0 plane")
        return points[..., :2]
    if points.shape[-1] != 3:
        raise DataError(f"{where}: a 3D scene needs 3D points, got {points.shape[-1]}D")
    return points
