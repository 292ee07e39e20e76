"""``peach-simulate checkpoint=<ckpt> context=<file|folder> mesh=<file|folder> out=<dir>
[format=vtu,xdmf,glb,gif] [task=0] [n_context=8] [mesh_task=..] [mesh_traj=8,9]
[batch_size=16] [compile=false]``

Encodes the context observations once, simulates every initial state, and writes each
rollout in the requested formats plus ``predictions.npz`` (all rollouts as arrays).

- ``context``: a dataset file (``.h5``: the first ``n_context`` trajectories of ``task``), an
  ``.npz`` with ``pc_pos`` [K, P, D], ``pc_frames`` [K] (and ``pc_type`` [K, P]), or a folder
  of such ``.npz`` files (one per context trajectory).
- ``compile=true``: rollouts through ``torch.compile`` (needs a C++ compiler): faster per
  batch once compiled, 4-45 s to compile; worth it for many initial states.
- ``mesh``: a dataset file (trajectories ``mesh_traj`` of ``mesh_task``: the initial state,
  the colliders' paths and the loads), or a file meshio reads (point data ``node_type``
  required), or a folder of such files.
"""

from __future__ import annotations

import sys
from pathlib import Path

import numpy as np

from peach.cli._options import check_bool, parse_options, run_main
from peach.errors import ConfigError, DataError

PROG = "peach-simulate"
OPTIONS = {
    "checkpoint": None,
    "context": None,
    "mesh": None,
    "out": None,
    "format": "vtu",
    "task": "0",
    "n_context": None,
    "mesh_task": None,
    "mesh_traj": None,
    "batch_size": "16",
    "params": None,
    "progress": "true",
    "compile": "false",
}
REQUIRED = ("checkpoint", "mesh", "out")


def parse_args(argv: list[str]) -> dict[str, str | None]:
    opts = parse_options(argv, OPTIONS, REQUIRED, __doc__)
    from peach.export import FORMATS

    for f in opts["format"].split(","):
        if f not in FORMATS:
            raise ConfigError(f"format={f}: expected one of {', '.join(FORMATS)}")
    for k in ("task", "n_context", "mesh_task", "batch_size"):
        v = opts[k]
        if v is not None and (not v.isdigit() or (k == "batch_size" and int(v) < 1)):
            raise ConfigError(f"{k}={v}: expected a non-negative integer")
    check_bool(opts, "progress")
    check_bool(opts, "compile")
    return opts


def _npz(path: Path) -> dict:
    with np.load(path, allow_pickle=False) as z:
        return {k: z[k] for k in z.files}


def read_contexts(path: Path, task: int, n: int | None) -> tuple[list[dict], float | None]:
    from peach.inference import contexts_from_file

    if not path.exists():
        raise DataError(f"context={path}: no such file or folder")
    if path.suffix == ".h5":
        from peach.data.format import read_root_attrs

        dt = float(read_root_attrs(path)["dt"])
        return contexts_from_file(path, task, n if n is not None else 8), dt
    files = sorted(path.glob("*.npz")) if path.is_dir() else [path]
    if not files:
        raise DataError(f"context={path}: holds no .npz files")
    return [_npz(f) for f in files][:n], None


def read_states(
    path: Path, task: int, trajs: list[int] | None, dim: int, first: int
) -> tuple[list[dict], list[str]]:
    from peach.inference import states_from_file

    if not path.exists():
        raise DataError(f"mesh={path}: no such file or folder")
    if path.suffix == ".h5":
        trajs = trajs if trajs is not None else [first]
        return states_from_file(path, task, trajs), [f"task{task}_traj{j}" for j in trajs]
    from peach.data.mesh_file import points_in_dim, read_mesh, triangles

    files = sorted(p for p in path.iterdir() if p.is_file()) if path.is_dir() else [path]
    states = []
    for f in files:
        m = read_mesh(f, f"mesh={f}")
        if "node_type" not in m.point_data:
            raise DataError(
                f"mesh={f}: point data 'node_type' is missing (0 free, 1 clamped, 2 scripted "
                "collider, 3 rigid body per node)"
            )
        states.append(
            {
                "mesh_pos": points_in_dim(np.asarray(m.points, np.float32), dim, f"mesh={f}"),
                "cells": triangles(m.cells, f"mesh={f}").astype(np.int64),
                "node_type": np.asarray(m.point_data["node_type"]).reshape(-1).astype(np.int8),
            }
        )
    return states, [f.stem for f in files]


def run(opts: dict) -> dict:
    import torch

    import peach
    from peach.export import export
    from peach.heap import reuse_freed_memory

    torch.set_num_threads(1)
    reuse_freed_memory()  # batched rollouts: no page faults on every new large tensor
    model = peach.load(opts["checkpoint"], compile=opts["compile"] == "true")
    task = int(opts["task"])
    n = int(opts["n_context"]) if opts["n_context"] else None
    contexts, dt = (
        ([], None)
        if model.consumes == "none" and not opts["context"]
        else read_contexts(Path(opts["context"] or ""), task, n)
    )
    params = [float(v) for v in opts["params"].split(",")] if opts["params"] else None
    latent = model.encode(contexts, params=params)
    trajs = [int(v) for v in opts["mesh_traj"].split(",")] if opts["mesh_traj"] else None
    mesh_task = int(opts["mesh_task"]) if opts["mesh_task"] is not None else task
    states, names = read_states(
        Path(opts["mesh"]), mesh_task, trajs, model.spec.dim, len(contexts) or 8
    )
    pred = model.simulate(
        states, latent, batch_size=int(opts["batch_size"]), progress=opts["progress"] == "true"
    )
    out = Path(opts["out"])
    out.mkdir(parents=True, exist_ok=True)
    written = []
    first_ctx = contexts[0]["pc_pos"] if contexts else None
    for traj, state, name in zip(pred, states, names, strict=True):
        for fmt in opts["format"].split(","):
            written.append(
                str(
                    export(
                        fmt,
                        out,
                        traj,
                        state["cells"],
                        state["node_type"],
                        dt=dt or 1.0,
                        name=name,
                        context=first_ctx,
                    )
                )
            )
    arrays = {f"{nm}_pred": p for nm, p in zip(names, pred, strict=True)}
    arrays |= {f"{nm}_cells": s["cells"] for nm, s in zip(names, states, strict=True)}
    np.savez(out / "predictions.npz", **arrays)
    written.append(str(out / "predictions.npz"))
    summary = {
        "checkpoint": opts["checkpoint"],
        "contexts": len(contexts),
        "rollouts": len(states),
        "files": written,
    }
    if all("truth" in s for s in states):
        summary["rollout_mse_world"] = float(
            np.mean([((p - s["truth"]) ** 2).mean() for p, s in zip(pred, states, strict=True)])
        )
    return summary


def main(argv: list[str] | None = None) -> int:
    return run_main(PROG, lambda: run(parse_args(sys.argv[1:] if argv is None else argv)))


if __name__ == "__main__":
    sys.exit(main())
