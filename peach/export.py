"""Predicted trajectories as files people can look at: ParaView series, GLB for the web, GIFs.

Shapes: ``traj [T, N, D]`` (world units, D = 2 or 3), ``cells [F, 3]``, ``node_type [N]``.
2D meshes are written in the z = 0 plane.  Every writer writes to a temporary name and
renames, so an interrupted export never leaves a half-written file under the final name.
"""

from __future__ import annotations

import json
import struct
from pathlib import Path

import numpy as np

from peach.errors import ConfigError
from peach.io import atomic_write

FORMATS = ("vtu", "xdmf", "glb", "gif")


def _xyz(traj: np.ndarray) -> np.ndarray:
    """``[T, N, 3]``: 2D positions get z = 0."""
    traj = np.asarray(traj, np.float64)
    if traj.shape[-1] == 2:
        traj = np.concatenate([traj, np.zeros((*traj.shape[:-1], 1))], axis=-1)
    return traj


def _point_data(traj: np.ndarray, node_type: np.ndarray, t: int) -> dict:
    x = _xyz(traj)
    return {"node_type": np.asarray(node_type, np.int32), "displacement": x[t] - x[0]}


def write_vtu(
    out_dir: Path, traj, cells, node_type, dt: float = 1.0, name: str = "rollout"
) -> Path:
    """One ``<name>_<t>.vtu`` per frame and ``<name>.pvd``, the time series ParaView opens."""
    import meshio

    out_dir.mkdir(parents=True, exist_ok=True)
    x = _xyz(traj)
    entries = []
    for t in range(x.shape[0]):
        f = out_dir / f"{name}_{t:04d}.vtu"
        mesh = meshio.Mesh(
            x[t], [("triangle", np.asarray(cells))], point_data=_point_data(traj, node_type, t)
        )
        atomic_write(f, lambda p, m=mesh: meshio.write(p, m, file_format="vtu"))
        entries.append(f'    <DataSet timestep="{t * dt:.9g}" part="0" file="{f.name}"/>')
    pvd = "\n".join(
        [
            '<?xml version="1.0"?>',
            '<VTKFile type="Collection" version="0.1">',
            "  <Collection>",
            *entries,
            "  </Collection>",
            "</VTKFile>",
            "",
        ]
    )
    return atomic_write(out_dir / f"{name}.pvd", lambda p: p.write_text(pvd))


def write_xdmf(
    out_dir: Path, traj, cells, node_type, dt: float = 1.0, name: str = "rollout"
) -> Path:
    """``<name>.xdmf``: one mesh, a displacement and node types per frame, the data inline
    (XML), so the file stands alone."""
    import meshio

    out_dir.mkdir(parents=True, exist_ok=True)
    x = _xyz(traj)

    def write(p: Path) -> None:
        with meshio.xdmf.TimeSeriesWriter(p, data_format="XML") as w:
            w.write_points_cells(x[0], [("triangle", np.asarray(cells))])
            for t in range(x.shape[0]):
                w.write_data(t * dt, point_data=_point_data(traj, node_type, t))

    return atomic_write(out_dir / f"{name}.xdmf", write)


def write_glb(
    out_dir: Path, traj, cells, node_type=None, dt: float = 1.0, name: str = "rollout"
) -> Path:
    """``<name>.glb``: the mesh with one morph target per frame and an animation that steps
    through them (glTF 2.0; three.js, Blender and model viewers play it)."""
    out_dir.mkdir(parents=True, exist_ok=True)
    x = _xyz(traj).astype(np.float32)
    T, N, _ = x.shape
    idx = np.asarray(cells, np.uint32).reshape(-1)
    blobs, views, accessors = [], [], []

    def add(arr: np.ndarray, target: int | None, acc: dict) -> int:
        off = sum(len(b) for b in blobs)
        data = arr.tobytes()
        blobs.append(data + b"\0" * (-len(data) % 4))
        view = {"buffer": 0, "byteOffset": off, "byteLength": len(data)}
        if target is not None:
            view["target"] = target
        views.append(view)
        accessors.append({"bufferView": len(views) - 1, "count": int(arr.shape[0]), **acc})
        return len(accessors) - 1

    def vec3(a: np.ndarray) -> dict:
        return {
            "componentType": 5126,
            "type": "VEC3",
            "min": a.min(0).tolist(),
            "max": a.max(0).tolist(),
        }

    base = add(x[0], 34962, vec3(x[0]))
    ind = add(idx, 34963, {"componentType": 5125, "type": "SCALAR"})
    targets = [{"POSITION": add(x[t] - x[0], 34962, vec3(x[t] - x[0]))} for t in range(1, T)]
    times = np.arange(T, dtype=np.float32) * dt
    # weights: at key t, target t-1 is on (frame 0 has every target off)
    weights = np.zeros((T, max(T - 1, 1)), np.float32)
    for t in range(1, T):
        weights[t, t - 1] = 1.0
    t_acc = add(
        times,
        None,
        {"componentType": 5126, "type": "SCALAR", "min": [0.0], "max": [float(times[-1])]},
    )
    w_acc = add(weights.reshape(-1), None, {"componentType": 5126, "type": "SCALAR"})
    prim = {"attributes": {"POSITION": base}, "indices": ind, "mode": 4}
    mesh = {"primitives": [prim], "name": name}
    doc = {
        "asset": {"version": "2.0", "generator": "peach"},
        "scene": 0,
        "scenes": [{"nodes": [0]}],
        "nodes": [{"mesh": 0, "name": name}],
        "meshes": [mesh],
        "buffers": [{"byteLength": sum(len(b) for b in blobs)}],
        "bufferViews": views,
        "accessors": accessors,
    }
    if T > 1:
        prim["targets"] = targets
        mesh["weights"] = [0.0] * (T - 1)
        doc["animations"] = [
            {
                "name": "rollout",
                "samplers": [{"input": t_acc, "output": w_acc, "interpolation": "STEP"}],
                "channels": [{"sampler": 0, "target": {"node": 0, "path": "weights"}}],
            }
        ]
    js = json.dumps(doc, separators=(",", ":")).encode()
    js += b" " * (-len(js) % 4)
    binary = b"".join(blobs)
    body = (
        struct.pack("<II", len(js), 0x4E4F534A)
        + js
        + struct.pack("<II", len(binary), 0x004E4942)
        + binary
    )
    glb = struct.pack("<III", 0x46546C67, 2, 12 + len(body)) + body
    return atomic_write(out_dir / f"{name}.glb", lambda p: p.write_bytes(glb))


def write_gif(
    out_dir: Path,
    traj,
    cells,
    node_type,
    dt: float = 1.0,
    name: str = "rollout",
    context: np.ndarray | None = None,
    fps: int = 10,
) -> Path:
    """``<name>.gif``: the predicted mesh per frame, beside the first context's point cloud
    (``context [K, P, D]``, world units) where one is given."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt
    from matplotlib.animation import FuncAnimation, PillowWriter

    out_dir.mkdir(parents=True, exist_ok=True)
    x = _xyz(traj)
    cells = np.asarray(cells)
    three_d = np.ptp(x[..., 2]) > 0
    panels = 2 if context is not None else 1
    kw = {"projection": "3d"} if three_d else {}
    fig = plt.figure(figsize=(4 * panels, 4))
    ax = fig.add_subplot(1, panels, 1, **kw)
    cax = fig.add_subplot(1, panels, 2, **kw) if context is not None else None
    lo, hi = x.reshape(-1, 3).min(0), x.reshape(-1, 3).max(0)
    ctx = None if context is None else _xyz(context)

    def frame(t: int):
        for a in (ax, cax):
            if a is not None:
                a.cla()
        if three_d:
            ax.plot_trisurf(x[t, :, 0], x[t, :, 1], x[t, :, 2], triangles=cells, color="#f28e2b")
            ax.set_xlim(lo[0], hi[0]), ax.set_ylim(lo[1], hi[1]), ax.set_zlim(lo[2], hi[2])
        else:
            ax.triplot(x[t, :, 0], x[t, :, 1], cells, color="#f28e2b", lw=0.6)
            ax.set_xlim(lo[0], hi[0]), ax.set_ylim(lo[1], hi[1]), ax.set_aspect("equal")
        ax.set_title(f"prediction, frame {t}")
        if cax is not None:
            k = min(int(t * len(ctx) / len(x)), len(ctx) - 1)
            pts = ctx[k]
            if three_d:
                cax.scatter(pts[:, 0], pts[:, 1], pts[:, 2], s=2, c="#666666")
            else:
                cax.scatter(pts[:, 0], pts[:, 1], s=2, c="#666666")
                cax.set_aspect("equal")
            cax.set_title("context (observed)")
        return []

    anim = FuncAnimation(fig, frame, frames=x.shape[0], blit=False)
    path = atomic_write(
        out_dir / f"{name}.gif", lambda p: anim.save(p, writer=PillowWriter(fps=fps))
    )
    plt.close(fig)
    return path


WRITERS = {"vtu": write_vtu, "xdmf": write_xdmf, "glb": write_glb, "gif": write_gif}


def export(
    fmt: str,
    out_dir: str | Path,
    traj,
    cells,
    node_type,
    dt: float = 1.0,
    name: str = "rollout",
    **kw,
) -> Path:
    """Write ``traj`` in format ``fmt`` (one of ``FORMATS``) to ``out_dir``; the main file."""
    if fmt not in WRITERS:
        raise ConfigError(f"format={fmt}: expected one of {', '.join(FORMATS)}")
    extra = kw if fmt == "gif" else {}  # only the GIF draws the context beside the mesh
    return WRITERS[fmt](Path(out_dir), traj, cells, node_type, dt=dt, name=name, **extra)
