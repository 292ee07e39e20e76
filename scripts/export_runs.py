"""Copy the small result files of finished runs into the repository (no checkpoints).

    python scripts/export_runs.py <runs root> <dest>
    python scripts/export_runs.py --pairs [--scene <scene>] [--name <pattern>] <runs root> <dest>
    python scripts/export_runs.py --slim <dir>

For every ``metrics.json`` under ``<runs root>``, copies it with ``config.yaml`` (Hydra's
resolved config, from the run directory or its ``.hydra/``), ``latents.npz`` and
``qualitative.npz`` when present, to ``<dest>/<path of the run relative to the root>/``,
so that ``peach-report <dest>`` rebuilds every report on any machine. A ``qualitative.npz``
that holds all C context clouds (runs made before it kept one) is copied with the first
cloud and ``n_context`` only, compressed: the report draws one. ``--slim`` does that in
place for every ``qualitative.npz`` under ``<dir>``.

``--pairs`` writes the benchmark's layout instead: ``<dest>/<method>_seed<k>.json`` (the
run's ``metrics.json``) with ``<dest>/<method>_seed<k>.yaml`` (its config) beside it, and
refuses to overwrite a pair from another run directory of the same name; the run's
``qualitative.npz`` and ``latents.npz`` go beside them as ``<name>.qualitative.npz`` (slimmed
as above) and ``<name>.latents.npz``, for the report's rollout and latent figures. ``--name`` sets
the file name from the run's ``metrics.json`` fields, e.g. ``ablation_aux_{aux}_seed{seed}``
for the ablations (default ``{method}_seed{seed}``).

Configs are copied with ``data_dir`` set to the project default (``data``): where the
datasets lay on the machine that trained is not part of the result (run identity ignores
it), and the committed files name nothing outside the repository.
"""

from __future__ import annotations

import argparse
import json
import os
import re
import shutil
from pathlib import Path

import numpy as np

FILES = ("metrics.json", "config.yaml", "latents.npz", "qualitative.npz")
DATA_DIR_LINE = re.compile(r"^data_dir:.*$", re.MULTILINE)


def copy_config(src: Path, dst: Path) -> None:
    """Copy a run's resolved ``config.yaml`` with its top-level ``data_dir`` set to ``data``."""
    dst.write_text(DATA_DIR_LINE.sub("data_dir: data", src.read_text()))


def slim_qualitative(src: Path, dst: Path) -> None:
    """Write ``src`` to ``dst`` keeping only the first context trajectory's clouds."""
    with np.load(src, allow_pickle=False) as z:
        a = {k: z[k] for k in z.files}
    if "n_context" not in a and a["context_pc"].shape[0] > 1:
        a["n_context"] = np.int64(a["context_pc"].shape[0])
        a["context_pc"], a["context_pc_type"] = a["context_pc"][:1], a["context_pc_type"][:1]
    tmp = dst.with_name(dst.name + ".tmp.npz")
    np.savez_compressed(tmp, **a)
    os.replace(tmp, dst)


def run_file(run: Path, name: str) -> Path | None:
    """``run``'s file ``name``; the config may lie in Hydra's ``.hydra/`` instead."""
    src = run / name
    if not src.exists() and name == "config.yaml":
        src = run / ".hydra" / "config.yaml"
    return src if src.exists() else None


def copy_run_file(src: Path, dst: Path) -> None:
    """Copy one of a run's ``FILES``: clouds slimmed, the data directory generalised."""
    if src.name == "qualitative.npz":
        slim_qualitative(src, dst)
    elif src.name == "config.yaml":
        copy_config(src, dst)
    else:
        shutil.copy2(src, dst)


def export(root: Path, dest: Path) -> list[Path]:
    out = []
    for m in sorted(root.rglob("metrics.json")):
        run = m.parent
        target = dest / run.relative_to(root)
        target.mkdir(parents=True, exist_ok=True)
        for name in FILES:
            if (src := run_file(run, name)) is not None:
                copy_run_file(src, target / name)
        out.append(target)
    return out


# where each of a run's FILES goes in the pairs layout, after the name
PAIR_SUFFIX = {
    "metrics.json": ".json",
    "config.yaml": ".yaml",
    "qualitative.npz": ".qualitative.npz",
    "latents.npz": ".latents.npz",
}


def export_pairs(
    root: Path, dest: Path, scene: str | None = None, pattern: str = "{method}_seed{seed}"
) -> list[Path]:
    """Each finished run under ``root`` (of ``scene`` only, when given) as
    ``<pattern>.json`` + ``.yaml`` in ``dest``, the pattern filled from its metrics."""
    out, seen = [], {}
    dest.mkdir(parents=True, exist_ok=True)
    for m in sorted(root.rglob("metrics.json")):
        d = json.loads(m.read_text())
        if scene is not None and d.get("scene") != scene:
            continue
        if run_file(m.parent, "config.yaml") is None:
            raise SystemExit(f"{m.parent}: no config.yaml beside metrics.json")
        try:
            name = pattern.format(**d)
        except KeyError as exc:
            raise SystemExit(f"--name {pattern}: {m} has no field {exc}") from None
        if name in seen:
            raise SystemExit(f"{m.parent} and {seen[name]} both give {name}: export them apart")
        seen[name] = m.parent
        for file in FILES:
            if (src := run_file(m.parent, file)) is not None:
                copy_run_file(src, dest / f"{name}{PAIR_SUFFIX[file]}")
        out.append(dest / f"{name}.json")
    return out


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("root", type=Path)
    ap.add_argument("dest", type=Path, nargs="?")
    ap.add_argument("--slim", action="store_true", help="slim qualitative.npz under root in place")
    ap.add_argument("--pairs", action="store_true", help="<method>_seed<k>.json + .yaml layout")
    ap.add_argument("--scene", default=None, help="with --pairs: only the runs of this scene")
    ap.add_argument(
        "--name", default="{method}_seed{seed}", help="with --pairs: file name from metrics fields"
    )
    a = ap.parse_args()
    if not a.root.is_dir():
        raise SystemExit(f"{a.root}: not a directory")
    if a.slim:
        files = sorted(a.root.rglob("qualitative.npz"))
        for f in files:
            slim_qualitative(f, f)
        print(f"slimmed {len(files)} qualitative.npz under {a.root}")
        return
    if a.dest is None:
        raise SystemExit("give a destination directory (or --slim)")
    if a.scene is not None and not a.pairs:
        raise SystemExit("--scene needs --pairs")
    done = export_pairs(a.root, a.dest, a.scene, a.name) if a.pairs else export(a.root, a.dest)
    print(f"exported {len(done)} runs to {a.dest}")


if __name__ == "__main__":
    main()
