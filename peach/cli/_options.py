"""The ``key=value`` options of peach-simulate, peach-observe and peach-import."""

from __future__ import annotations

import json
import sys
from collections.abc import Callable, Mapping, Sequence

from peach.errors import ConfigError, PeachError


def parse_options(
    argv: Sequence[str], defaults: Mapping[str, str | None], required: Sequence[str], doc: str
) -> dict[str, str | None]:
    """``defaults`` updated from ``key=value`` arguments; ``-h``/``--help`` prints ``doc``.
    Unknown keys and missing required ones are refused by name."""
    opts = dict(defaults)
    for a in argv:
        if a in ("-h", "--help"):
            print(doc)
            sys.exit(0)
        if "=" not in a:
            raise ConfigError(f"expected key=value, got {a!r} (options: {', '.join(defaults)})")
        k, v = a.split("=", 1)
        if k not in defaults:
            raise ConfigError(f"unknown option {k!r}; options: {', '.join(defaults)}")
        opts[k] = v
    missing = [k for k in required if not opts[k]]
    if missing:
        raise ConfigError(f"missing {', '.join(f'{k}=' for k in missing)}")
    return opts


def check_bool(opts: Mapping[str, str | None], key: str) -> bool:
    if opts[key] not in ("true", "false"):
        raise ConfigError(f"{key}={opts[key]}: expected true or false")
    return opts[key] == "true"


def run_main(prog: str, work: Callable[[], object]) -> int:
    """Run ``work`` and print its summary as JSON; a ``PeachError`` becomes one line on
    stderr and exit status 2."""
    try:
        summary = work()
    except PeachError as exc:
        print(f"{prog}: error: {exc}", file=sys.stderr)
        return 2
    print(json.dumps(summary, indent=2))
    return 0
