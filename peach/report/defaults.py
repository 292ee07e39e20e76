"""Whether a run's variant settings are the shipped configs' current defaults.

Runs of one method that differ in a setting (``encoder.hparams.displacement_scale=1.0``
against ``auto``) form separate groups; the report shows the one of the current defaults
first. A setting ``<group>.<path>`` is looked up in ``conf/<group>/<name>.yaml``, where
``<name>`` is the run's own ``<group>.name``; values given by interpolation (a scene's
sizes) or not in that file are unknown.
"""

from __future__ import annotations

from collections.abc import Iterable, Mapping
from functools import lru_cache

import yaml

from peach.paths import conf_dir
from peach.training.identity import flatten

_MISSING = object()


@lru_cache(maxsize=64)
def _group_file(group: str, name: str) -> dict[str, object]:
    """``conf/<group>/<name>.yaml`` flattened to dotted keys; empty when unreadable."""
    try:
        path = conf_dir() / group / f"{name}.yaml"
        data = yaml.safe_load(path.read_text()) if path.is_file() else None
    except (OSError, yaml.YAMLError):  # conf_dir raises FileNotFoundError, an OSError
        return {}
    return flatten(data) if isinstance(data, dict) else {}


def config_default(key: str, settings: Mapping[str, object]) -> object:
    """The shipped default of the flattened ``key`` for a run with ``settings``, or
    ``_MISSING`` when the configs do not fix it."""
    group, _, rest = key.partition(".")
    name = settings.get(f"{group}.name")
    if not rest or not isinstance(name, str):
        return _MISSING
    value = _group_file(group, name).get(rest, _MISSING)
    if isinstance(value, str) and "${" in value:
        return _MISSING
    return value


def _at_default(key: str, settings: Mapping[str, object]) -> bool | None:
    """Whether ``settings`` holds ``key`` at its shipped default; None when unknown."""
    value = config_default(key, settings)
    if value is _MISSING or key not in settings:
        return None
    return value == settings[key]


def is_default(keys: Iterable[str], settings: Mapping[str, object] | None) -> bool | None:
    """True when every one of ``keys`` has its shipped default in ``settings``, False when
    one has another value, None when a key's default is unknown."""
    if settings is None:
        return None
    verdicts = [_at_default(k, settings) for k in keys]
    if False in verdicts:
        return False
    return None if None in verdicts else True


def off_default(keys: Iterable[str], settings: Mapping[str, object] | None) -> list[str]:
    """Those of ``keys`` that ``settings`` holds with another value than the shipped default
    (keys whose default is unknown are left out)."""
    if settings is None:
        return []
    return [k for k in keys if _at_default(k, settings) is False]
