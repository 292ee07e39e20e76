"""Read every byte of a dataset file and check it, naming the file, task and dataset at fault.

Files written by ``peach-data`` carry an HDF5 Fletcher-32 checksum on every dataset, so a
flipped byte inside a chunk fails the read instead of yielding a wrong coordinate.
"""

from __future__ import annotations

import hashlib
import json
from pathlib import Path

import h5py
import numpy as np

from peach.data.format import check_file, check_trajectory
from peach.errors import DataError


def verify_file(
    path: str | Path,
    scene: str | None = None,
    dim: int | None = None,
    preset: str | None = None,
) -> dict:
    """Check ``path`` completely; returns ``{"tasks", "trajectories", "checksummed", "sha256",
    "field_sha256", "environment"}``.

    ``checksummed`` is False for files written before datasets carried checksums: their
    structure and values are checked, but a flipped byte could go unnoticed. ``sha256`` is a
    digest of the content (task parameters and every dataset's name, dtype, shape and values,
    in sorted order), not of the file's bytes, which HDF5 lays out differently from run to
    run: two files with equal digests hold the same data. ``field_sha256`` digests each field
    (``params``, ``mesh_pos``, ``sdf_value``, ...) over the whole file, so that two builds
    whose ``sha256`` differ show which fields do (the solves, the ray casts or the SDF).
    ``environment`` is the file's record of the process that generated it (``None`` for files
    written before it existed; the raw text if it is not JSON: it is informational only).
    """
    path = Path(path)
    attrs = check_file(path, scene=scene, dim=dim, preset=preset)
    n_traj, checksummed = 0, True
    digest = hashlib.sha256()
    fields: dict = {}  # one sha256 per field name: where two builds differ

    def add(field: str, head: str, data: bytes) -> None:
        for h in (digest, fields.setdefault(field, hashlib.sha256())):
            h.update(head.encode())
            h.update(data)

    with h5py.File(path, "r") as f:
        tasks = sorted(k for k in f if k.startswith("task_"))
        if not tasks:
            raise DataError(f"{path}: holds no task groups")
        for t in tasks:
            params = np.asarray(f[t].attrs.get("params", []), np.float64)
            if params.shape != (len(attrs["param_names"]),) or not np.isfinite(params).all():
                raise DataError(
                    f"{path}: {t} attribute 'params' must be {len(attrs['param_names'])} finite "
                    f"numbers, got {params.tolist()}"
                )
            add("params", f"{t}:params", params.tobytes())
            for j in sorted(k for k in f[t] if k.startswith("traj_")):
                g, rec = f[t][j], {}
                for name in sorted(g):
                    ds = g[name]
                    checksummed &= bool(ds.fletcher32)
                    try:
                        rec[name] = ds[()]
                    except OSError as exc:
                        raise DataError(
                            f"{path}: {t}/{j}/{name} is corrupt (checksum or read failure: "
                            f"{exc}); regenerate the file"
                        ) from None
                    a = rec[name]
                    if a.dtype.kind == "f" and not np.isfinite(a).all():
                        raise DataError(f"{path}: {t}/{j}/{name} holds non-finite values")
                    a = np.ascontiguousarray(a)
                    add(name, f"{t}/{j}/{name}:{a.dtype.str}:{a.shape}", a.tobytes())
                check_trajectory(rec, int(attrs["dim"]), f"{path}: {t}/{j}")
                n_traj += 1
    return {
        "tasks": len(tasks),
        "trajectories": n_traj,
        "checksummed": checksummed,
        "sha256": digest.hexdigest(),
        "field_sha256": {k: h.hexdigest() for k, h in sorted(fields.items())},
        "environment": _recorded_environment(attrs.get("environment")),
    }


def _recorded_environment(text: str | None) -> dict | str | None:
    if text is None:
        return None
    try:
        return json.loads(text)
    except ValueError:
        return str(text)
