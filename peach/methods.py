"""The methods as their configs declare them (``conf/method/*.yaml``), read once.

A method file names the components it sets (``override /encoder: ...``) and how reports show
it (``method_style``: label, colour, column order), so the report and the run identity read
these facts from the configs instead of keeping copies.
"""

from __future__ import annotations

from dataclasses import dataclass, field
from functools import cache

import yaml

from peach.paths import conf_dir


@dataclass(frozen=True)
class Method:
    name: str
    components: dict[str, str] = field(default_factory=dict)  # group -> option
    label: str | None = None
    color: str | None = None
    order: int | None = None


@cache
def methods() -> dict[str, Method]:
    """Every ``conf/method/<name>.yaml``, by name."""
    out = {}
    for path in sorted((conf_dir() / "method").glob("*.yaml")):
        doc = yaml.safe_load(path.read_text()) or {}
        components = {}
        for item in doc.get("defaults", []):
            if isinstance(item, dict):
                for k, v in item.items():
                    components[k.replace("override", "").strip(" /")] = str(v)
        style = doc.get("method_style") or {}
        out[path.stem] = Method(
            path.stem, components, style.get("label"), style.get("color"), style.get("order")
        )
    return out


def method(name: str) -> Method | None:
    return methods().get(name)
