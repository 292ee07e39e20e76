"""Where the Hydra configs live: ``conf/`` in a checkout, ``peach/_conf`` in a wheel."""

from __future__ import annotations

from pathlib import Path

_PKG = Path(__file__).resolve().parent


def conf_dir() -> Path:
    for candidate in (_PKG / "_conf", _PKG.parent / "conf"):
        if (candidate / "data.yaml").is_file():
            return candidate
    raise FileNotFoundError(
        f"peach configs not found next to {_PKG} (looked for _conf/ and ../conf/)"
    )
