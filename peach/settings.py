"""Settings checked up front, in one place: one line per bad value, before any file is written.

Each rule names an option, the type and range it allows; ``check`` walks a config and raises
one ``ConfigError`` listing every option that breaks its rule, e.g.
``trainer.lr=nan: expected a finite number > 0``.
"""

from __future__ import annotations

import math
from collections.abc import Callable, Mapping
from dataclasses import dataclass

from peach.errors import ConfigError

_MISSING = object()


@dataclass(frozen=True)
class Rule:
    key: str
    kind: str  # "int" | "float" | "bool" | "choice" | "int_list" | "path"
    low: float | None = None  # inclusive
    high: float | None = None  # exclusive for floats with open_high, else inclusive
    open_low: bool = False
    open_high: bool = False
    nullable: bool = False
    choices: tuple[str, ...] = ()

    def allowed(self) -> str:
        if self.kind == "choice":
            text = "one of " + ", ".join(self.choices)
        elif self.kind == "bool":
            text = "true or false"
        elif self.kind == "path":
            text = "a local file path"
        else:
            what = {
                "int": "an integer",
                "float": "a finite number",
                "int_list": "a list of integers",
            }
            text = what[self.kind] + self._range()
        return text + (" or null" if self.nullable else "")

    def _range(self) -> str:
        lo = None if self.low is None else f"{'>' if self.open_low else '>='} {self.low:g}"
        hi = None if self.high is None else f"{'<' if self.open_high else '<='} {self.high:g}"
        if lo and hi:
            return f" in {'(' if self.open_low else '['}{self.low:g}, {self.high:g}{')' if self.open_high else ']'}"
        return f" {lo or hi}" if lo or hi else ""

    def _in_range(self, x: float) -> bool:
        if self.low is not None and (x <= self.low if self.open_low else x < self.low):
            return False
        return self.high is None or (x < self.high if self.open_high else x <= self.high)

    def ok(self, v: object) -> bool:
        if v is None:
            return self.nullable
        if self.kind == "bool":
            return isinstance(v, bool)
        if self.kind == "choice":
            return isinstance(v, str) and v in self.choices
        if self.kind == "path":
            return isinstance(v, str) and bool(v.strip())
        if self.kind == "int_list":
            return (
                isinstance(v, list | tuple)
                and len(v) > 0
                and all(isinstance(x, int) and not isinstance(x, bool) for x in v)
                and all(self._in_range(x) for x in v)
            )
        if isinstance(v, bool):
            return False
        if self.kind == "int":
            return isinstance(v, int) and self._in_range(v)
        return isinstance(v, int | float) and math.isfinite(v) and self._in_range(float(v))


def _get(cfg: Mapping, key: str) -> object:
    node: object = cfg
    for part in key.split("."):
        if not isinstance(node, Mapping) or part not in node:
            return _MISSING
        node = node[part]
    return node


def check(
    cfg: Mapping, rules: tuple[Rule, ...], extra: Callable[[Mapping], list[str]] | None = None
) -> None:
    """Raise ``ConfigError`` naming every option of ``cfg`` (a plain, resolved dict) that breaks
    its rule; options the config does not have are not checked."""
    bad = []
    for r in rules:
        v = _get(cfg, r.key)
        if v is not _MISSING and not r.ok(v):
            bad.append(f"{r.key}={v!r}: expected {r.allowed()}")
    if extra is not None:
        bad += extra(cfg)
    if bad:
        raise ConfigError("invalid settings:\n  " + "\n  ".join(bad))


TRAIN_RULES = (
    Rule("seed", "int", low=0),
    Rule("num_threads", "int", low=1),
    Rule("jobs", "int", low=1),
    Rule("data_jobs", "int", low=1),
    Rule("data_seed", "int", low=0),
    Rule("skip_existing", "bool"),
    Rule("ckpt_path", "path", nullable=True),
    Rule("trainer.max_steps", "int", low=1),
    Rule("trainer.batch_size", "int", low=1),
    Rule("trainer.val_every", "int", low=1),
    Rule("trainer.checkpoint_every", "int", low=1),
    Rule("trainer.lr", "float", low=0, open_low=True),
    Rule("trainer.weight_decay", "float", low=0),
    Rule("trainer.lr_schedule", "choice", choices=("cosine", "constant")),
    Rule("trainer.grad_clip", "float", low=0),
    Rule("trainer.ema_decay", "float", low=0, high=1, open_low=True, open_high=True, nullable=True),
    Rule("trainer.context_min", "int", low=1),
    Rule("trainer.context_max", "int", low=1),
    Rule("trainer.targets_per_task", "int", low=1),
    Rule("trainer.max_val_targets", "int", low=1, nullable=True),
    Rule("trainer.max_test_targets", "int", low=1, nullable=True),
    Rule("trainer.test_context_sizes", "int_list", low=1),
    Rule("trainer.num_workers", "int", low=0),
    Rule("trainer.detect_nan", "bool"),
    Rule("trainer.progress", "bool"),
    Rule("trainer.stability", "bool"),
    Rule("trainer.accelerator", "choice", choices=("cpu", "gpu", "cuda", "mps", "auto")),
    Rule("trainer.devices", "int", low=1),
    Rule("trainer.num_nodes", "int", low=1),
    Rule("trainer.strategy", "choice", choices=("auto", "ddp")),
    Rule("aux.weight", "float", low=0),
    Rule("aux.start_step", "int", low=0),
    Rule("aux.ramp_steps", "int", low=0),
    Rule("logger.csv", "bool"),
    Rule("logger.wandb", "bool"),
)

DATA_RULES = (
    Rule("seed", "int", low=0),
    Rule("jobs", "int", low=1),
    Rule("progress", "bool"),
    Rule("verify", "bool"),
    Rule("assemble", "bool"),
)


def parse_shard(value: object) -> tuple[int, int] | None:
    """``"I/N"`` -> (I, N) with 0 <= I < N; None for null; ``ConfigError`` otherwise."""
    if value is None:
        return None
    parts = str(value).split("/")
    if len(parts) == 2 and all(p.strip().isdigit() for p in parts):
        i, n = (int(p) for p in parts)
        if 0 <= i < n:
            return i, n
    raise ConfigError(f"shard={value!r}: expected I/N with 0 <= I < N, e.g. shard=0/4")


def _train_relations(cfg: Mapping) -> list[str]:
    bad = []
    lo, hi = _get(cfg, "trainer.context_min"), _get(cfg, "trainer.context_max")
    if isinstance(lo, int) and isinstance(hi, int) and lo > hi:
        bad.append(f"trainer.context_min={lo}, trainer.context_max={hi}: expected min <= max")
    devices, nodes = _get(cfg, "trainer.devices"), _get(cfg, "trainer.num_nodes")
    batch = _get(cfg, "trainer.batch_size")
    if all(isinstance(v, int) and v > 0 for v in (devices, nodes, batch)):
        world = devices * nodes
        if batch % world:
            bad.append(
                f"trainer.batch_size={batch} is the global batch, split across "
                f"trainer.devices x trainer.num_nodes = {world} processes: expected a multiple "
                f"of {world}"
            )
    return bad


def check_train(cfg: Mapping) -> None:
    check(cfg, TRAIN_RULES, _train_relations)


def _data_relations(cfg: Mapping) -> list[str]:
    try:
        parse_shard(_get(cfg, "shard") if _get(cfg, "shard") is not _MISSING else None)
    except ConfigError as exc:
        return [str(exc)]
    return []


def check_data(cfg: Mapping) -> None:
    check(cfg, DATA_RULES, _data_relations)
