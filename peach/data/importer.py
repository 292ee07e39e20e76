"""Own simulations as a dataset: mesh time series (meshio) + a YAML manifest -> the HDF5
format (docs/dataset_format.md), with point clouds and SDF targets sensed as the built-in
scenes sense theirs. The manifest layout is in docs/own_data.md.
"""

from __future__ import annotations

import glob
import os
from dataclasses import dataclass, field
from pathlib import Path

import h5py
import numpy as np

import peach
from peach.data.format import check_trajectory, root_attrs, split_path, task_name, traj_name
from peach.data.generate import prepare_data_dir, traj_rng
from peach.data.mesh_file import meshio_errors, points_in_dim, read_mesh, triangles
from peach.errors import DataError
from peach.fem.mesh import boundary_edges
from peach.sensing import Camera2D, Camera3D, sensed_record
from peach.sensing.point_to_mesh import DEFORMABLE_TYPES, object_surface

SPLITS = ("train", "val", "test", "test_ood")
NODE_TYPES = {"free": 0, "clamped": 1, "collider": 2, "rigid": 3}
MANIFEST = "dataset.yaml"


@dataclass
class Trajectory:
    files: list[Path]  # one file per frame, or one XDMF time series
    node_type: dict[str, list[int]] = field(default_factory=dict)  # overrides point data
    where: str = ""
    displacement: str | None = None  # point-data field added to the points


@dataclass
class ImportSpec:
    name: str
    dim: int
    dt: float
    param_names: list[str]
    tasks: dict[str, list[tuple[np.ndarray, list[Trajectory]]]]  # split -> (params, trajs)
    sensing: dict
    source: Path


def _fail(where: str, msg: str) -> DataError:
    return DataError(f"{where}: {msg}")


def _number(value) -> float | None:
    """A float from a YAML number or numeric string (YAML 1.1 reads ``1e-3`` as a string)."""
    if isinstance(value, bool):
        return None
    try:
        return float(value)
    except (TypeError, ValueError):
        return None


def _sensing(value, dim: int, where: str) -> dict:
    """The manifest's ``sensing:`` block, checked: sizes, SDF box, cameras."""
    s = dict(value or {}) if isinstance(value, dict | None) else None
    if s is None:
        raise _fail(f"{where}: sensing", "expected a mapping")
    for key in ("n_points", "n_sdf_queries"):
        if key in s and not (isinstance(s[key], int) and s[key] > 0):
            raise _fail(f"{where}: sensing.{key}", f"expected a positive integer, got {s[key]!r}")
    if "near_sigma" in s and not (_number(s["near_sigma"]) or 0) > 0:
        raise _fail(f"{where}: sensing.near_sigma", f"expected metres > 0, got {s['near_sigma']!r}")
    if "sdf_box" in s:
        try:
            box = np.asarray(s["sdf_box"], dtype=np.float64)
        except (TypeError, ValueError):
            box = None
        if box is None or box.shape != (2, dim) or not (box[0] < box[1]).all():
            raise _fail(
                f"{where}: sensing.sdf_box",
                f"expected [[min x.. ], [max x..]] of {dim} values each, min < max",
            )
    cams = s.get("cameras")
    if cams is not None:
        if not isinstance(cams, list) or not all(isinstance(c, dict) for c in cams):
            raise _fail(f"{where}: sensing.cameras", "expected a list of camera mappings")
        cls = Camera3D if dim == 3 else Camera2D
        try:
            built = [cls(**{k: tuple(v) if isinstance(v, list) else v for k, v in c.items()})
                     for c in cams]  # fmt: skip
            for c in built:
                c.rays()  # refuses a bad field of view, size or direction
        except (TypeError, ValueError) as exc:
            raise _fail(f"{where}: sensing.cameras", f"{exc} ({cls.__name__} fields)") from None
        s["cameras"] = built
    return s


def _indices(value, where: str) -> list[int]:
    """Node indices from a list of integers and "a-b" ranges (inclusive)."""
    out: list[int] = []
    for v in value if isinstance(value, list) else [value]:
        if isinstance(v, int):
            out.append(v)
        elif isinstance(v, str) and "-" in v:
            a, b = v.split("-", 1)
            if not (a.strip().isdigit() and b.strip().isdigit()):
                raise _fail(where, f"expected node indices or 'a-b' ranges, got {v!r}")
            out.extend(range(int(a), int(b) + 1))
        else:
            raise _fail(where, f"expected node indices or 'a-b' ranges, got {v!r}")
    return out


def read_manifest(path: str | Path) -> ImportSpec:
    """The checked manifest (``dataset.yaml``, or a folder holding one)."""
    import yaml

    path = Path(path)
    if path.is_dir():
        path = path / MANIFEST
    if not path.exists():
        raise DataError(f"source={path}: no such manifest (expected {MANIFEST})")
    try:
        m = yaml.safe_load(path.read_text()) or {}
    except yaml.YAMLError as exc:
        raise _fail(str(path), f"not valid YAML ({exc})") from None
    for key in ("name", "dim", "dt", "param_names", "splits"):
        if key not in m:
            raise _fail(str(path), f"missing key {key!r}")
    name = str(m["name"])
    if not name.replace("_", "").isalnum():
        raise _fail(f"{path}: name", f"use letters, digits and '_' only, got {name!r}")
    if m["dim"] not in (2, 3):
        raise _fail(f"{path}: dim", f"expected 2 or 3, got {m['dim']!r}")
    dt = _number(m["dt"])
    if dt is None or not dt > 0:
        raise _fail(f"{path}: dt", f"expected seconds > 0, got {m['dt']!r}")
    if not isinstance(m["param_names"], list):
        raise _fail(f"{path}: param_names", "expected a list of names")
    names = [str(n) for n in m["param_names"]]
    base = path.parent
    tasks: dict = {}
    if not isinstance(m["splits"], dict):
        raise _fail(f"{path}: splits", "expected a mapping of split name -> list of tasks")
    for split, entries in m["splits"].items():
        if split not in SPLITS:
            raise _fail(f"{path}: splits", f"unknown split {split!r}; expected {SPLITS}")
        tasks[split] = []
        if not isinstance(entries, list | None):
            raise _fail(f"{path}: splits.{split}", "expected a list of tasks")
        for i, task in enumerate(entries or []):
            where = f"{path}: splits.{split}[{i}]"
            if not isinstance(task, dict):
                raise _fail(where, "expected a mapping with params and trajectories")
            params = np.asarray(task.get("params", []), dtype=np.float64)
            if params.shape != (len(names),):
                raise _fail(f"{where}.params", f"expected {len(names)} values ({names})")
            trajs = []
            for j, entry in enumerate(task.get("trajectories") or []):
                w = f"{where}.trajectories[{j}]"
                if not isinstance(entry, str | dict):
                    raise _fail(w, "expected a file pattern or a mapping with files")
                entry = {"files": entry} if isinstance(entry, str) else dict(entry)
                pattern = str(base / str(entry.get("files", "")))
                files = sorted(Path(p) for p in glob.glob(pattern))
                if not files:
                    raise _fail(w, f"no file matches {pattern}")
                types = entry.get("node_type") or {}
                unknown = sorted(set(types) - set(NODE_TYPES))
                if unknown:
                    raise _fail(
                        f"{w}.node_type", f"unknown type(s) {unknown}; expected {list(NODE_TYPES)}"
                    )
                types = {k: _indices(v, f"{w}.node_type.{k}") for k, v in types.items()}
                shift = entry.get("displacement", m.get("displacement"))
                trajs.append(Trajectory(files, types, w, None if shift is None else str(shift)))
            if not trajs:
                raise _fail(where, "a task needs at least one trajectory")
            tasks[split].append((params, trajs))
    for need in ("train", "val"):
        if not tasks.get(need):
            raise _fail(f"{path}: splits", f"the {need!r} split is missing or empty")
    if not (tasks.get("test") or tasks.get("test_ood")):
        raise _fail(f"{path}: splits", "needs a 'test' (or 'test_ood') split")
    return ImportSpec(
        name, int(m["dim"]), dt, names, tasks, _sensing(m.get("sensing"), int(m["dim"]), str(path)),
        base,
    )  # fmt: skip


def read_series(traj: Trajectory, dim: int) -> dict[str, np.ndarray]:
    """mesh_pos [T, N, D], cells [F, 3], node_type [N] (and node_load [T, N, D]) of one
    trajectory. Positions are each frame's points, plus the trajectory's ``displacement``
    (a point-data field) when given; an XDMF time series has one set of points, so it needs
    the field."""
    import meshio

    displacement = traj.displacement
    frames = []  # (points, point_data)
    cell_blocks = None
    if len(traj.files) == 1 and traj.files[0].suffix == ".xdmf":
        if displacement is None:
            raise _fail(traj.where, "an XDMF series needs `displacement:` (its point-data "
                        "field of node displacements) in the manifest")  # fmt: skip
        with (
            meshio_errors(traj.files[0], f"{traj.where} ({traj.files[0]})"),
            meshio.xdmf.TimeSeriesReader(traj.files[0]) as r,
        ):
            points, cell_blocks = r.read_points_cells()
            for k in range(r.num_steps):
                frames.append((points, r.read_data(k)[1]))
    else:
        for f in traj.files:
            m = read_mesh(f, f"{traj.where} ({f})")
            cell_blocks = m.cells if cell_blocks is None else cell_blocks
            frames.append((m.points, m.point_data))
    cells = triangles(cell_blocks, f"{traj.where}: the meshes")
    pos = []
    for k, (points, pd) in enumerate(frames):
        x = np.asarray(points, np.float64)
        if displacement is not None:
            if displacement not in pd:
                raise _fail(traj.where, f"frame {k} has no point-data field {displacement!r}")
            x = x + np.asarray(pd[displacement], np.float64)
        if len(pos) and x.shape != pos[0].shape:
            raise _fail(traj.where, f"frame {k} has {len(x)} nodes, frame 0 has {len(pos[0])}")
        pos.append(x)
    pos = points_in_dim(np.stack(pos), dim, traj.where)
    N = pos.shape[1]
    pd0 = frames[0][1]
    if "node_type" in pd0:
        node_type = np.asarray(pd0["node_type"]).reshape(-1)
        if node_type.shape != (N,):
            raise _fail(
                traj.where, f"point data node_type has {node_type.size} values for {N} nodes"
            )
        node_type = node_type.astype(np.int8)
    elif traj.node_type:
        node_type = np.zeros(N, np.int8)
    else:
        raise _fail(traj.where, "no node types: give point data 'node_type' or `node_type:` "
                    f"lists ({', '.join(NODE_TYPES)}) in the manifest")  # fmt: skip
    for kind, idx in traj.node_type.items():
        if idx and (min(idx) < 0 or max(idx) >= N):
            raise _fail(f"{traj.where}.node_type.{kind}", f"node indices must lie in [0, {N})")
        node_type[idx] = NODE_TYPES[kind]
    rec = {
        "mesh_pos": pos.astype(np.float32),
        "cells": cells,
        "node_type": node_type,
    }
    if "node_load" in pd0:
        lacking = [k for k, (_, pd) in enumerate(frames) if "node_load" not in pd]
        if lacking:
            raise _fail(traj.where, f"frame(s) {lacking} lack the node_load field frame 0 has")
        load = np.stack([np.asarray(pd["node_load"], np.float64)[:, :dim] for _, pd in frames])
        rec["node_load"] = load.astype(np.float32)
    return rec


def _bodies(rec: dict, dim: int, where: str) -> tuple[list[tuple[np.ndarray, int]], np.ndarray]:
    """Surfaces to sense: the deformable object (label 0) and the colliders (label 1), as
    triangles (3D) or boundary edges (2D); and the object's surface for the SDF."""
    cells, node_type = rec["cells"], rec["node_type"]
    try:
        surface = object_surface(cells, node_type, dim)
    except ValueError as exc:
        raise DataError(f"{where}: {exc}") from None
    other = cells[~np.isin(node_type, DEFORMABLE_TYPES)[cells].any(1)]
    if len(other):
        return [(surface, 0), (other if dim == 3 else boundary_edges(other), 1)], surface
    return [(surface, 0)], surface


def _cameras(sensing: dict, dim: int, lo: np.ndarray, hi: np.ndarray) -> list:
    if sensing.get("cameras"):
        return sensing["cameras"]  # built and checked by read_manifest
    centre, extent = 0.5 * (lo + hi), float(np.max(hi - lo))
    if dim == 3:  # one oblique camera from the front, above
        eye = centre + 1.5 * extent * np.array([0.0, -1.0, 1.0]) / np.sqrt(2.0)
        return [Camera3D(tuple(eye), tuple(centre), fov_deg=60.0)]
    eye = centre + np.array([0.0, 1.5 * extent])  # one camera above the plane's scene
    return [Camera2D(tuple(eye), tuple(centre), fov_deg=90.0, n_rays=2048)]


def sense(
    rec: dict, spec: ImportSpec, box, cameras, rng: np.random.Generator, where: str = "trajectory"
) -> dict:
    """The full record: ``rec``'s mesh fields plus point clouds and SDF targets."""
    bodies, surface = _bodies(rec, spec.dim, where)
    s = spec.sensing
    edges = rec["mesh_pos"][0][rec["cells"][:, [0, 1]]]
    near = float(
        s.get("near_sigma", 0.5 * np.median(np.linalg.norm(edges[:, 0] - edges[:, 1], axis=1)))
    )
    out = sensed_record(
        rec, bodies, cameras, int(s.get("n_points", 1024)), surface,
        int(s.get("n_sdf_queries", 256)), box, near, rng,
    )  # fmt: skip
    return out


# records read for the scene's bounds are kept for writing up to this size, so that a small
# import reads every file once; a larger one reads the rest again rather than hold it all
KEEP_BYTES = 512 * 2**20


def _box(spec: ImportSpec, kept: dict) -> tuple[np.ndarray, np.ndarray]:
    """The SDF box: the manifest's ``sdf_box``, else every frame of every trajectory padded
    by 10 %. Fills ``kept`` with the records it read, keyed ``(split, task, traj)``."""
    if "sdf_box" in spec.sensing:
        lo, hi = (np.asarray(b, np.float64) for b in spec.sensing["sdf_box"])
        return lo, hi
    lo, hi = np.full(spec.dim, np.inf), np.full(spec.dim, -np.inf)
    size = 0
    for split, tasks in spec.tasks.items():
        for i, (_, trajs) in enumerate(tasks):
            for j, tr in enumerate(trajs):
                rec = read_series(tr, spec.dim)
                pos = rec["mesh_pos"]
                lo, hi = np.minimum(lo, pos.min((0, 1))), np.maximum(hi, pos.max((0, 1)))
                size += sum(v.nbytes for v in rec.values())
                if size <= KEEP_BYTES:
                    kept[split, i, j] = rec
    pad = 0.1 * (hi - lo)
    return lo - pad, hi + pad


def import_dataset(
    source: str | Path, data_dir: str | Path, preset: str = "imported", seed: int = 0,
    progress: bool = True,
) -> dict[str, Path]:  # fmt: skip
    """Write every split of the manifest at ``source`` to
    ``<data_dir>/<name>/<preset>/<split>.h5`` (each atomically: a temporary file, then a
    rename; an existing split file is never overwritten). Returns the paths."""
    spec = read_manifest(source)
    data_dir = Path(data_dir)
    paths = {s: split_path(data_dir, spec.name, preset, s) for s in spec.tasks}
    exist = [str(p) for p in paths.values() if p.exists()]
    if exist:
        raise DataError(f"{', '.join(exist)} exist(s): delete them or choose another preset=")
    prepare_data_dir(data_dir)
    kept: dict = {}
    box = _box(spec, kept)
    cameras = _cameras(spec.sensing, spec.dim, *box)
    units = [
        (s, i, j)
        for s, ts in spec.tasks.items()
        for i, (_, tr) in enumerate(ts)
        for j in range(len(tr))
    ]
    bar = None
    if progress:
        from tqdm import tqdm

        bar = tqdm(total=len(units), desc=f"import {spec.name}", unit="traj")
    tmps = {s: p.with_name(p.name + ".tmp") for s, p in paths.items()}
    try:  # every split is written before any is renamed: a bad trajectory leaves nothing
        for split, tasks in spec.tasks.items():
            paths[split].parent.mkdir(parents=True, exist_ok=True)
            _write(tmps[split], spec, split, tasks, preset, seed, box, cameras, kept, bar)
        for split, tmp in tmps.items():
            os.replace(tmp, paths[split])
    finally:
        for tmp in tmps.values():
            tmp.unlink(missing_ok=True)
    if bar is not None:
        bar.close()
    return paths


def _write(tmp, spec, split, tasks, preset, seed, box, cameras, kept, bar) -> None:
    with h5py.File(tmp, "w") as f:
        f.attrs.update(
            root_attrs(
                spec.name,
                spec.dim,
                spec.dt,
                spec.param_names,
                seed,
                f"peach-{peach.__version__}/import",
                preset,
                len(tasks),
                min(len(t) for _, t in tasks),
            )
        )
        for i, (params, trajs) in enumerate(tasks):
            g = f.create_group(task_name(i))
            g.attrs["params"] = params
            for j, tr in enumerate(trajs):
                rec = kept.pop((split, i, j), None) or read_series(tr, spec.dim)
                rec = sense(rec, spec, box, cameras, traj_rng(seed, split, i, j), tr.where)
                check_trajectory(rec, spec.dim, tr.where)
                tg = g.create_group(traj_name(j))
                for key, value in rec.items():
                    tg.create_dataset(key, data=value, compression="lzf", fletcher32=True)
                if bar is not None:
                    bar.update()
