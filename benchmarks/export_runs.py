"""Copy the small result files of finished runs into the repository (no checkpoints).

    python benchmarks/export_runs.py <runs root> <dest> [--name-from experiment]

For every ``metrics.json`` under ``<runs root>``, copies it with ``config.yaml`` (Hydra's
resolved config, from the run directory or its ``.hydra/``), ``latents.npz`` and
``qualitative.npz`` when present, to ``<dest>/<path of the run relative to the root>/``,
so that ``peach-report <dest>`` rebuilds every report on any machine.
"""

from __future__ import annotations

import argparse
import shutil
from pathlib import Path

FILES = ("metrics.json", "config.yaml", "latents.npz", "qualitative.npz")


def export(root: Path, dest: Path) -> list[Path]:
    out = []
    for m in sorted(root.rglob("metrics.json")):
        run = m.parent
        target = dest / run.relative_to(root)
        target.mkdir(parents=True, exist_ok=True)
        for name in FILES:
            src = run / name
            if not src.exists() and name == "config.yaml":
                src = run / ".hydra" / "config.yaml"
            if src.exists():
                shutil.copy2(src, target / name)
        out.append(target)
    return out


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("root", type=Path)
    ap.add_argument("dest", type=Path)
    a = ap.parse_args()
    if not a.root.is_dir():
        raise SystemExit(f"{a.root}: not a directory")
    done = export(a.root, a.dest)
    print(f"exported {len(done)} runs to {a.dest}")


if __name__ == "__main__":
    main()
