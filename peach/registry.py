"""Name -> class registries for every plugin kind, filled lazily from entry points.

A registry in the spirit of fvcore's ``Registry``: ``@REGISTRY.register("name")`` adds a
class, ``REGISTRY.get("name")`` returns it.  Entry points in the group of the registry
(``peach.encoders`` ...) are discovered on first lookup and imported only when their name is
asked for, so a broken third-party plugin does not break the others.
"""

from __future__ import annotations

from collections.abc import Callable, Iterator
from importlib.metadata import EntryPoint, entry_points
from typing import Any

from peach.errors import PluginError


class Registry:
    def __init__(self, kind: str, group: str) -> None:
        self.kind = kind  # "encoder", "scene", ... for messages
        self.group = group  # entry-point group, e.g. "peach.encoders"
        self._classes: dict[str, type] = {}
        self._entry_points: dict[str, EntryPoint] | None = None

    def register(self, name: str) -> Callable[[type], type]:
        def deco(cls: type) -> type:
            self._add(name, cls)
            return cls

        return deco

    def _add(self, name: str, cls: type) -> None:
        old = self._classes.get(name)
        if old is not None and old is not cls:
            raise PluginError(
                f"{self.kind} {name!r} registered twice: by {old.__module__}.{old.__qualname__} "
                f"and by {cls.__module__}.{cls.__qualname__}; rename one of them"
            )
        cls.registered_name = name
        self._classes[name] = cls

    def _discover(self) -> dict[str, EntryPoint]:
        if self._entry_points is None:
            self._entry_points = {}
            for ep in entry_points(group=self.group):
                other = self._entry_points.get(ep.name)
                if other is not None and other.value != ep.value:
                    raise PluginError(
                        f"{self.kind} {ep.name!r} is provided twice in entry-point group "
                        f"{self.group!r}: by {other.value} and by {ep.value}"
                    )
                self._entry_points[ep.name] = ep
        return self._entry_points

    def names(self) -> list[str]:
        return sorted(set(self._classes) | set(self._discover()))

    def get(self, name: str) -> type:
        if name in self._classes:
            return self._classes[name]
        ep = self._discover().get(name)
        if ep is None:
            raise PluginError(
                f"unknown {self.kind} {name!r}; available: {', '.join(self.names()) or '(none)'}"
            )
        try:
            cls = ep.load()
        except Exception as exc:  # any import-time failure of a plugin
            dist = getattr(ep, "dist", None)
            pkg = f"package {dist.name!r}" if dist is not None else "its package"
            raise PluginError(
                f"{self.kind} plugin {name!r} ({ep.value}) from {pkg} failed to import: "
                f"{type(exc).__name__}: {exc}"
            ) from exc
        self._add(name, cls)
        return cls

    def build(self, name: str, **kwargs: Any) -> Any:
        return self.get(name)(**kwargs)

    def __contains__(self, name: str) -> bool:
        return name in self.names()

    def __iter__(self) -> Iterator[str]:
        return iter(self.names())


ENCODERS = Registry("encoder", "peach.encoders")
AGGREGATORS = Registry("aggregator", "peach.aggregators")
SIMULATORS = Registry("simulator", "peach.simulators")
AUX_LOSSES = Registry("aux loss", "peach.aux_losses")
SCENES = Registry("scene", "peach.scenes")
