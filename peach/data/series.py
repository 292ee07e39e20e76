"""A dataset written back out as mesh time series plus the ``dataset.yaml`` that
``peach-import`` reads: the layout own simulations take (docs/own_data.md), made from a
built-in dataset so the round trip can be checked."""

from __future__ import annotations

from pathlib import Path

import numpy as np

from peach.data.dataset import TaskStore
from peach.data.format import split_path
from peach.data.importer import MANIFEST
from peach.errors import DataError
from peach.io import atomic_write_text


def export_series(
    data_dir: str | Path, scene: str, preset: str, out: str | Path, fmt: str = "vtu",
    name: str | None = None, cameras: list[dict] | None = None,
) -> Path:  # fmt: skip
    """Every split of ``<data_dir>/<scene>/<preset>`` as one series per trajectory under
    ``out/<split>/`` (``fmt``: ``vtu``, one file per frame holding its positions, or
    ``xdmf``, one file: frame 0's points and a ``displacement`` field per frame), with the
    manifest ``out/dataset.yaml`` (dataset ``name``, default ``<scene>_own``). The manifest's
    sensing takes the dataset's cloud sizes; ``cameras`` places the sensors (default: the
    importer's one camera). Known loads (``node_load``) are not written out."""
    from peach.export import write_vtu, write_xdmf

    if fmt not in ("vtu", "xdmf"):
        raise ValueError(f"fmt must be vtu or xdmf, got {fmt!r}")
    out = Path(out)
    splits, attrs, first = {}, None, None
    for split in ("train", "val", "test", "test_ood"):
        path = split_path(data_dir, scene, preset, split)
        if not path.exists():
            continue
        store = TaskStore(path)
        attrs = attrs or store.attrs
        tasks = []
        for i in range(store.n_tasks):
            trajs = []
            for j in range(store.n_traj(i)):
                rec = store.traj(i, j)
                first = first or rec
                args = (rec["mesh_pos"], rec["cells"], rec["node_type"], float(store.attrs["dt"]))
                stem = f"task{i:03d}_traj{j:02d}"
                if fmt == "vtu":
                    write_vtu(out / split / stem, *args, name="frame")
                    trajs.append(f"{split}/{stem}/frame_*.vtu")
                else:
                    write_xdmf(out / split, *args, name=stem)
                    trajs.append(f"{split}/{stem}.xdmf")
            tasks.append({"params": store.params(i).tolist(), "trajectories": trajs})
        splits[split] = tasks
    if attrs is None:
        raise DataError(f"no split file under {Path(data_dir) / scene / preset}")
    sensing = {
        "n_points": int(first["pc_pos"].shape[1]),
        "n_sdf_queries": int(first["sdf_query"].shape[1]),
    }
    if cameras:
        sensing["cameras"] = cameras
    manifest = {
        "name": name or f"{scene}_own",
        "dim": int(attrs["dim"]),
        "dt": float(attrs["dt"]),
        "param_names": [str(n) for n in np.asarray(attrs["param_names"])],
        "displacement": "displacement" if fmt == "xdmf" else None,
        "sensing": sensing,
        "splits": splits,
    }
    import yaml

    atomic_write_text(out / MANIFEST, yaml.safe_dump(manifest, sort_keys=False))
    return out / MANIFEST


def main(argv: list[str] | None = None) -> None:
    import argparse

    ap = argparse.ArgumentParser(
        prog="python -m peach.data.series",
        description="Write a dataset out as mesh time series plus the dataset.yaml "
        "that peach-import reads.",
    )
    ap.add_argument("data_dir")
    ap.add_argument("scene")
    ap.add_argument("preset")
    ap.add_argument("out")
    ap.add_argument("--format", choices=("vtu", "xdmf"), default="vtu")
    ap.add_argument("--name", default=None, help="the dataset name (default <scene>_own)")
    a = ap.parse_args(argv)
    print(export_series(a.data_dir, a.scene, a.preset, a.out, a.format, a.name))


if __name__ == "__main__":
    main()
