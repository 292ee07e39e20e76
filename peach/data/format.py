"""The HDF5 dataset format (a contract, see docs/dataset_format.md): names, dtypes, checks."""

from __future__ import annotations

import json
from pathlib import Path
from typing import Any

import h5py
import numpy as np

from peach.environment import environment
from peach.errors import DataError

FORMAT_VERSION = 1
SPLITS = ("train", "val", "test", "test_ood")
# node_type values whose positions a simulator predicts: free (0) and rigid-body (3) nodes;
# clamped (1) and scripted-collider (2) nodes are known inputs
PREDICTED_NODE_TYPES = (0, 3)

ROOT_ATTRS = ("format_version", "scene", "dim", "dt", "param_names", "seed", "generator")

# field -> (dtype, number of dims); "D" in the docs is the file's ``dim``
TRAJ_FIELDS: dict[str, tuple[type, int]] = {
    "mesh_pos": (np.float32, 3),  # [T, N, D]
    "cells": (np.int32, 2),  # [F, 3]
    "node_type": (np.int8, 1),  # [N]
    "pc_pos": (np.float32, 3),  # [K, P, D]
    "pc_type": (np.int8, 2),  # [K, P]
    "pc_frames": (np.int32, 1),  # [K]
    "sdf_query": (np.float32, 3),  # [K, Q, D]
    "sdf_value": (np.float32, 2),  # [K, Q]
}
OPTIONAL_TRAJ_FIELDS: dict[str, tuple[type, int]] = {"node_load": (np.float32, 3)}  # [T, N, D]


def split_path(data_dir: str | Path, scene: str, preset: str, split: str) -> Path:
    return Path(data_dir) / scene / preset / f"{split}.h5"


def task_name(i: int) -> str:
    return f"task_{i:05d}"


def traj_name(j: int) -> str:
    return f"traj_{j:02d}"


def root_attrs(
    scene: str,
    dim: int,
    dt: float,
    param_names,
    seed: int,
    generator: str,
    preset: str,
    n_tasks: int,
    trajectories_per_task: int,
) -> dict[str, Any]:
    """The root attributes of a split file, typed as the format stores them."""
    return {
        "format_version": FORMAT_VERSION,
        "scene": scene,
        "dim": dim,
        "dt": dt,
        "param_names": np.array(list(param_names), dtype=h5py.string_dtype()),
        "seed": seed,
        "generator": generator,
        "preset": preset,
        "n_tasks": n_tasks,
        "trajectories_per_task": trajectories_per_task,
        # outside the content digest: it explains two builds whose digests differ
        "environment": json.dumps(environment(), sort_keys=True),
    }


def check_trajectory(record: dict[str, np.ndarray], dim: int, where: str) -> None:
    """Raise DataError naming ``where`` and the field when a record breaks the format."""
    for name, (dtype, ndim) in (TRAJ_FIELDS | OPTIONAL_TRAJ_FIELDS).items():
        if name not in record:
            if name in TRAJ_FIELDS:
                raise DataError(f"{where}: missing field {name!r}")
            continue
        a = record[name]
        if a.dtype != dtype or a.ndim != ndim:
            raise DataError(
                f"{where}/{name}: expected {np.dtype(dtype).name} with {ndim} dims, "
                f"got {a.dtype.name} with shape {a.shape}"
            )
    T, N, D = record["mesh_pos"].shape
    K = record["pc_frames"].shape[0]
    if D != dim:
        raise DataError(f"{where}/mesh_pos: spatial dim {D}, file says dim={dim}")
    expect = {
        "node_type": (N,),
        "pc_pos": (K, record["pc_pos"].shape[1], dim),
        "pc_type": record["pc_pos"].shape[:2],
        "sdf_query": (K, record["sdf_query"].shape[1], dim),
        "sdf_value": record["sdf_query"].shape[:2],
    }
    if "node_load" in record:
        expect["node_load"] = (T, N, dim)
    for name, shape in expect.items():
        if record[name].shape != tuple(shape):
            raise DataError(f"{where}/{name}: shape {record[name].shape}, expected {tuple(shape)}")
    if record["cells"].shape[1] != 3 or record["cells"].min() < 0 or record["cells"].max() >= N:
        raise DataError(f"{where}/cells: must be [F, 3] node indices in [0, {N})")
    if record["pc_frames"].min() < 0 or record["pc_frames"].max() >= T:
        raise DataError(f"{where}/pc_frames: frame indices must lie in [0, {T})")


def read_root_attrs(path: str | Path) -> dict[str, Any]:
    """Open ``path`` and return its root attributes, checking the format version first."""
    path = Path(path)
    try:
        f = h5py.File(path, "r")
    except OSError as exc:
        raise DataError(f"{path}: not a readable HDF5 file ({exc})") from exc
    with f:
        attrs = dict(f.attrs)
    if "format_version" not in attrs:
        raise DataError(f"{path}: not a peach dataset (no root attribute 'format_version')")
    if int(attrs["format_version"]) != FORMAT_VERSION:
        raise DataError(
            f"{path}: format_version {int(attrs['format_version'])}, this peach reads and writes "
            f"format_version {FORMAT_VERSION}; regenerate it or use another data_dir"
        )
    missing = [a for a in ROOT_ATTRS if a not in attrs]
    if missing:
        raise DataError(f"{path}: missing root attributes {missing}")
    attrs["param_names"] = [str(n) for n in np.asarray(attrs["param_names"]).astype(str)]
    attrs["scene"] = str(attrs["scene"])
    return attrs


def check_file(
    path: str | Path,
    scene: str | None = None,
    dim: int | None = None,
    preset: str | None = None,
) -> dict[str, Any]:
    """Root attributes of a dataset file, refusing another version, scene, dimension or
    preset (files from before the ``preset`` attribute pass that check)."""
    attrs = read_root_attrs(path)
    if scene is not None and attrs["scene"] != scene:
        raise DataError(f"{path}: holds scene {attrs['scene']!r}, the config asks for {scene!r}")
    if dim is not None and int(attrs["dim"]) != dim:
        raise DataError(f"{path}: dim={int(attrs['dim'])}, the config's scene has dim={dim}")
    if preset is not None and "preset" in attrs and str(attrs["preset"]) != preset:
        raise DataError(
            f"{path}: holds preset {str(attrs['preset'])!r}, the config asks for {preset!r} "
            "(a file copied between preset folders?)"
        )
    if scene is not None:
        _check_scene_version(path, attrs)
    return attrs


def _check_scene_version(path: str | Path, attrs: dict[str, Any]) -> None:
    """Refuse a file whose generator wrote another version of a registered scene (its
    physics or presets changed since): training on it would mix two datasets under one name.
    Imported datasets and scenes no plugin registers pass."""
    from peach.registry import SCENES

    name = attrs["scene"]
    if name not in SCENES:
        return
    generator = str(attrs["generator"])
    prefix = f"/{name}-"
    if prefix not in generator:  # not written by peach-data (e.g. peach-import)
        return
    found = generator.rsplit(prefix, 1)[1]
    current = str(SCENES.get(name).version)
    if found != current:
        raise DataError(
            f"{path}: generated by version {found} of scene {name!r} ({generator}); this "
            f"peach generates version {current}: regenerate it (peach-data) in another "
            "data_dir or delete the old files"
        )
