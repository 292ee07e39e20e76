"""Picture of one stored trajectory: mesh and observed point cloud at a few frames.

python -m peach.report.plot_sample data/deforming_block/small/train.h5 docs/scenes/deforming_block.png

2D scenes are drawn as meshes in the plane, 3D scenes (``dim`` = 3) as surfaces in matplotlib's
3D axes (vertical axis stretched when the scene is flat, e.g. a sheet's small deflections).
"""

from __future__ import annotations

import argparse
from pathlib import Path

import h5py
import numpy as np

from peach.data.format import check_file, task_name, traj_name


def _group(f, path, task: int, traj: int):
    """The ``traj_XX`` group of task ``task``, or a DataError naming what exists."""
    from peach.errors import DataError

    tasks = sorted(k for k in f if k.startswith("task_"))
    if task_name(task) not in f:
        raise DataError(f"{path}: no task {task} (--task); the file has tasks 0..{len(tasks) - 1}")
    trajs = sorted(k for k in f[task_name(task)] if k.startswith("traj_"))
    if traj_name(traj) not in f[task_name(task)]:
        raise DataError(
            f"{path}: task {task} has no trajectory {traj} (--traj); it has 0..{len(trajs) - 1}"
        )
    return f[task_name(task)][traj_name(traj)]


def _load(path, task: int, traj: int, dim: int):
    """Root attributes and (mesh_pos, cells, node_type, pc_pos, pc_type, pc_frames, params)
    of one trajectory of a ``dim``-D dataset."""
    attrs = check_file(path)
    if int(attrs["dim"]) != dim:
        raise ValueError(f"{path}: this plot needs a {dim}D scene, got dim={attrs['dim']}")
    with h5py.File(path, "r") as f:
        g = _group(f, path, task, traj)
        keys = ("mesh_pos", "cells", "node_type", "pc_pos", "pc_type", "pc_frames")
        arrays = tuple(g[k][()] for k in keys)
        return attrs, (*arrays, f[task_name(task)].attrs["params"])


def plot_trajectory_2d(
    path: str | Path, out: str | Path, task: int = 0, traj: int = 0, n_panels: int = 4
) -> Path:
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    attrs, (pos, cells, nt, pc, pct, pcf, params) = _load(path, task, traj, dim=2)
    ks = np.linspace(0, len(pcf) - 1, n_panels).round().astype(int)
    fig, axes = plt.subplots(1, n_panels, figsize=(3.2 * n_panels, 3.4), sharex=True, sharey=True)
    obj_cells = cells[(nt[cells] != 2).all(1)]
    col_cells = cells[(nt[cells] == 2).all(1)]
    for ax, k in zip(np.atleast_1d(axes), ks, strict=True):
        x = pos[pcf[k]]
        ax.triplot(x[:, 0], x[:, 1], obj_cells, color="0.55", lw=0.5)
        if len(col_cells):
            ax.triplot(x[:, 0], x[:, 1], col_cells, color="tab:red", lw=0.4, alpha=0.5)
        ax.scatter(*pc[k][pct[k] == 0].T, s=2, c="tab:blue", label="object points")
        ax.scatter(*pc[k][pct[k] == 1].T, s=2, c="tab:orange", label="collider points")
        ax.scatter(*x[nt == 1].T, s=6, c="k", marker="s", label="clamped nodes")
        ax.set_title(f"frame {pcf[k]}")
        ax.set_aspect("equal")
    np.atleast_1d(axes)[0].legend(loc="lower left", fontsize=6)
    names = ", ".join(f"{n}={v:.3g}" for n, v in zip(attrs["param_names"], params, strict=True))
    fig.suptitle(f"{attrs['scene']} {task_name(task)}/{traj_name(traj)} ({names})")
    fig.tight_layout()
    out = Path(out)
    out.parent.mkdir(parents=True, exist_ok=True)
    fig.savefig(out, dpi=110)
    plt.close(fig)
    return out


def plot_trajectory_3d(
    path: str | Path, out: str | Path, task: int = 0, traj: int = 0, n_panels: int = 4
) -> Path:
    """3D scenes: deformable surface (coloured by height), collider / rigid-body surfaces
    (red), observed points coloured by label, clamped nodes, at ``n_panels`` observed frames."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    attrs, (pos, cells, nt, pc, pct, pcf, params) = _load(path, task, traj, dim=3)
    ks = np.linspace(0, len(pcf) - 1, n_panels).round().astype(int)
    body = np.isin(nt, (2, 3))  # scripted colliders and rigid bodies
    obj_cells = cells[~body[cells].all(1)]
    col_cells = cells[body[cells].all(1)]
    lo = np.minimum(pos.reshape(-1, 3).min(0), pc.reshape(-1, 3).min(0))
    hi = np.maximum(pos.reshape(-1, 3).max(0), pc.reshape(-1, 3).max(0))
    span = np.maximum(hi - lo, 1e-12)
    # flat scenes: stretch the vertical axis to at least 20 % of the plan size
    box = (span[0], span[1], max(span[2], 0.2 * max(span[0], span[1])))
    stretched = span[2] < 0.2 * max(span[0], span[1])
    z_obj = pos[:, ~body, 2]
    zmin, zmax = float(z_obj.min()), float(z_obj.max())
    fig = plt.figure(figsize=(3.6 * n_panels, 3.8))
    for p, k in enumerate(ks):
        ax = fig.add_subplot(1, n_panels, p + 1, projection="3d")
        x = pos[pcf[k]]
        ax.plot_trisurf(
            x[:, 0], x[:, 1], x[:, 2], triangles=obj_cells, cmap="viridis", vmin=zmin,
            vmax=zmax if zmax > zmin else zmin + 1e-12, linewidth=0.2, edgecolor="0.4",
            alpha=0.55,
        )  # fmt: skip
        if len(col_cells):
            ax.plot_trisurf(
                x[:, 0], x[:, 1], x[:, 2], triangles=col_cells, color="tab:red", alpha=0.35,
                linewidth=0.1,
            )  # fmt: skip
        for lab, colour, name in ((0, "tab:blue", "object points"), (1, "tab:orange", "collider points")):  # fmt: skip
            pts = pc[k][pct[k] == lab]
            if len(pts):
                ax.scatter(*pts.T, s=0.8, c=colour, label=name, depthshade=False)
        ax.scatter(*x[nt == 1].T, s=4, c="k", marker="s", label="clamped nodes")
        ax.set_xlim(lo[0], hi[0])
        ax.set_ylim(lo[1], hi[1])
        mid = 0.5 * (lo[2] + hi[2])
        ax.set_zlim(mid - 0.5 * box[2], mid + 0.5 * box[2])
        ax.set_box_aspect(box)
        ax.view_init(elev=25, azim=-60)
        ax.tick_params(labelsize=5)
        ax.set_title(f"frame {pcf[k]}", fontsize=9)
    fig.axes[0].legend(loc="upper left", fontsize=6)
    names = ", ".join(f"{n}={v:.3g}" for n, v in zip(attrs["param_names"], params, strict=True))
    note = " (vertical axis stretched)" if stretched else ""
    fig.suptitle(f"{attrs['scene']} {task_name(task)}/{traj_name(traj)} ({names}){note}")
    fig.tight_layout()
    out = Path(out)
    out.parent.mkdir(parents=True, exist_ok=True)
    fig.savefig(out, dpi=110)
    plt.close(fig)
    return out


def plot_trajectory(
    path: str | Path, out: str | Path, task: int = 0, traj: int = 0, n_panels: int = 4
) -> Path:
    """Picture of one trajectory of a 2D or 3D dataset file (by the file's ``dim``)."""
    dim = int(check_file(path)["dim"])
    fn = plot_trajectory_3d if dim == 3 else plot_trajectory_2d
    return fn(path, out, task, traj, n_panels)


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("file")
    ap.add_argument("out")
    ap.add_argument("--task", type=int, default=0)
    ap.add_argument("--traj", type=int, default=0)
    a = ap.parse_args()
    print(plot_trajectory(a.file, a.out, a.task, a.traj))


if __name__ == "__main__":
    main()
