"""``peach-import source=<folder or dataset.yaml> data_dir=<dir> [preset=imported] [seed=0]
[progress=true]``

Turns your own simulations (meshio-readable time series and a ``dataset.yaml`` naming the
splits, tasks, material parameters and node types; docs/own_data.md) into the dataset format,
with point clouds and SDF targets sensed as for the built-in scenes. Train on it with
``peach-train scene=imported scene.name=<name> scene.dim=<dim> preset.data=<preset>``.
"""

from __future__ import annotations

import sys

from peach.cli._options import check_bool, parse_options, run_main
from peach.errors import ConfigError

PROG = "peach-import"
OPTIONS = {"source": None, "data_dir": None, "preset": "imported", "seed": "0", "progress": "true"}
REQUIRED = ("source", "data_dir")


def parse_args(argv: list[str]) -> dict[str, str | None]:
    opts = parse_options(argv, OPTIONS, REQUIRED, __doc__)
    if not opts["seed"].isdigit():
        raise ConfigError(f"seed={opts['seed']}: expected a non-negative integer")
    if not opts["preset"].replace("_", "").isalnum():
        raise ConfigError(f"preset={opts['preset']}: use letters, digits and '_' only")
    check_bool(opts, "progress")
    return opts


def run(opts: dict) -> dict:
    from peach.data.importer import import_dataset

    paths = import_dataset(
        opts["source"],
        opts["data_dir"],
        preset=opts["preset"],
        seed=int(opts["seed"]),
        progress=opts["progress"] == "true",
    )
    return {split: str(p) for split, p in paths.items()}


def main(argv: list[str] | None = None) -> int:
    return run_main(PROG, lambda: run(parse_args(sys.argv[1:] if argv is None else argv)))


if __name__ == "__main__":
    sys.exit(main())
