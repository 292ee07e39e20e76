"""``peach-import source=<folder or dataset.yaml> data_dir=<dir> [preset=imported] [seed=0]
[progress=true]``

Turns your own simulations (meshio-readable time series and a ``dataset.yaml`` naming the
splits, tasks, material parameters and node types; docs/own_data.md) into the dataset format,
with point clouds and SDF targets sensed as for the built-in scenes. Train on it with
``peach-train scene=imported scene.name=<name> scene.dim=<dim> preset.data=<preset>``.
"""

from __future__ import annotations

import json
import sys

from peach.errors import ConfigError, PeachError

PROG = "peach-import"
OPTIONS = {"source": None, "data_dir": None, "preset": "imported", "seed": "0", "progress": "true"}
REQUIRED = ("source", "data_dir")


def parse_args(argv: list[str]) -> dict[str, str | None]:
    opts = dict(OPTIONS)
    for a in argv:
        if a in ("-h", "--help"):
            print(__doc__)
            sys.exit(0)
        if "=" not in a:
            raise ConfigError(f"expected key=value, got {a!r} (options: {', '.join(OPTIONS)})")
        k, v = a.split("=", 1)
        if k not in OPTIONS:
            raise ConfigError(f"unknown option {k!r}; options: {', '.join(OPTIONS)}")
        opts[k] = v
    missing = [k for k in REQUIRED if not opts[k]]
    if missing:
        raise ConfigError(f"missing {', '.join(f'{k}=' for k in missing)}")
    if not opts["seed"].isdigit():
        raise ConfigError(f"seed={opts['seed']}: expected a non-negative integer")
    if not opts["preset"].replace("_", "").isalnum():
        raise ConfigError(f"preset={opts['preset']}: use letters, digits and '_' only")
    if opts["progress"] not in ("true", "false"):
        raise ConfigError(f"progress={opts['progress']}: expected true or false")
    return opts


def main(argv: list[str] | None = None) -> int:
    try:
        opts = parse_args(sys.argv[1:] if argv is None else argv)
        from peach.data.importer import import_dataset

        paths = import_dataset(
            opts["source"],
            opts["data_dir"],
            preset=opts["preset"],
            seed=int(opts["seed"]),
            progress=opts["progress"] == "true",
        )
    except PeachError as exc:
        print(f"{PROG}: error: {exc}", file=sys.stderr)
        return 2
    print(json.dumps({split: str(p) for split, p in paths.items()}, indent=2))
    return 0


if __name__ == "__main__":
    sys.exit(main())
