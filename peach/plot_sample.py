"""Picture of one stored trajectory: mesh and observed point cloud at a few frames.

python -m peach.plot_sample data/deforming_block/small/train.h5 docs/scenes/deforming_block.png
"""

from __future__ import annotations

import argparse
from pathlib import Path

import h5py
import numpy as np

from peach.data.format import check_file, task_name, traj_name


def plot_trajectory_2d(
    path: str | Path, out: str | Path, task: int = 0, traj: int = 0, n_panels: int = 4
) -> Path:
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    attrs = check_file(path)
    if int(attrs["dim"]) != 2:
        raise ValueError(f"{path}: plot_trajectory_2d needs a 2D scene, got dim={attrs['dim']}")
    with h5py.File(path, "r") as f:
        g = f[task_name(task)][traj_name(traj)]
        pos, cells, nt = g["mesh_pos"][()], g["cells"][()], g["node_type"][()]
        pc, pct, pcf = g["pc_pos"][()], g["pc_type"][()], g["pc_frames"][()]
        params = f[task_name(task)].attrs["params"]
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


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("file")
    ap.add_argument("out")
    ap.add_argument("--task", type=int, default=0)
    ap.add_argument("--traj", type=int, default=0)
    a = ap.parse_args()
    print(plot_trajectory_2d(a.file, a.out, a.task, a.traj))


if __name__ == "__main__":
    main()
