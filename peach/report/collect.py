"""Find run outputs and read them into :class:`Run` records.

A report input is a run directory, a folder searched recursively (a sweep, several sweeps) or
a metrics file itself. Every file whose name ends in ``metrics.json`` counts, and every
``<name>.json`` with a ``<name>.yaml`` beside it (the benchmark's ``<method>_seed<k>.json``
with its config as ``<method>_seed<k>.yaml``): the contract's
``<run_dir>/metrics.json`` as well as collected copies such as ``peach_seed0_metrics.json``
and ``no_context_seed0_metrics.json`` kept side by side in one folder (``docs/results/...``).
A pair's rollout and latent files are ``<name>.qualitative.npz`` and ``<name>.latents.npz``.

The run's resolved Hydra config supplies what ``metrics.json`` does not hold (model size,
augmentation on/off, experiment name). It is ``config.yaml`` (or ``.hydra/config.yaml``) next to
a ``metrics.json``, and ``<prefix>config.yaml`` next to a ``<prefix>metrics.json``. Without a
config the model size falls back to the preset name in the metrics and augmentation to "n/a".
Runs that agree on everything the group key names but whose configs differ in another
setting (a learning rate, a kernel size) are told apart by ``variant`` rather than averaged.
"""

from __future__ import annotations

import json
import math
from collections import defaultdict
from dataclasses import dataclass, field, replace
from pathlib import Path

import yaml

from peach.errors import PeachError
from peach.latent_spread import latent_spread
from peach.report.defaults import is_default, off_default
from peach.report.latents import Latents, load_latents
from peach.training.identity import ADDED_DEFAULTS, DERIVED_KEYS, RESULT_NEUTRAL_KEYS, flatten

METRICS_SUFFIX = "metrics.json"
LATENTS_SUFFIX = "latents.npz"
QUALITATIVE_SUFFIX = "qualitative.npz"

# Config keys (and key prefixes) that never make two runs different experiments: the seed
# (the replicates) and the settings that change no result (peach.training.identity).
# ``sizes.max_steps`` only feeds ``trainer.max_steps``, which is compared (and the steps
# trained are part of the group key): a run given ``trainer.max_steps=N`` on the command line
# and one whose scene default became N are seeds of one group.
BOOKKEEPING_KEYS = ("seed", *RESULT_NEUTRAL_KEYS, *DERIVED_KEYS, "sizes.max_steps")

# Settings added after runs were recorded, with the value the code used before the key
# existed: an older config lacking one is compared as if it held that value, so that runs
# of the old and the new default are not averaged as seeds. The run-directory check's own
# table (``ADDED_DEFAULTS``) is part of it, so a key added there counts here too.
LEGACY_DEFAULTS: dict[str, object] = {
    **ADDED_DEFAULTS,
    "simulator.hparams.output_scale": 1.0,
    "simulator.hparams.normalize_inputs": False,
    "trainer.targets_per_task": 1,
    "simulator.hparams.time_patch": 1,
    "trainer.ema_decay": None,
    "aux.weight": 1.0,
    "sizes.aux_weight": 1.0,
    "aux.start_step": 0,
    "aux.ramp_steps": 0,
    "sizes.aux_start_step": 0,
    "sizes.aux_ramp_steps": 0,
}


class ReportInputError(PeachError):
    """A report input path does not exist or holds no metrics file."""


@dataclass(frozen=True)
class GroupKey:
    """What makes runs replicates of each other: everything but the seed.

    ``steps`` is the number of optimiser steps trained (``metrics.json["train"]["steps"]``;
    None when absent), so a 2,000-step and a 4,000-step run are never averaged as seeds.
    """

    scene: str
    method: str
    aux: str
    augment: bool | None
    size: str
    steps: int | None = None
    variant: str = ""  # other config settings that differ between otherwise equal runs

    def sort_key(self) -> tuple:
        return (
            self.scene,
            self.method,
            self.aux,
            {True: 0, None: 1, False: 2}[self.augment],
            self.size,
            self.steps is None,
            self.steps or 0,
            self.variant,
        )


@dataclass(frozen=True)
class Stability:
    """``metrics.json["stability"]``: test MSE under perturbed context point clouds."""

    diverged_fraction: float | None
    noise: dict[float, float]  # test-time noise std (normalised units) -> MSE
    dropout: dict[float, float]  # fraction of context points dropped -> MSE
    context_size: int | None = None
    diverge_factor: float | None = None


@dataclass(frozen=True)
class Run:
    """One training run, as far as the report needs it."""

    metrics_path: Path
    scene: str  # scene name plus " (<split>)" when the test set was not the "test" split
    method: str
    aux: str
    augment: bool | None
    size: str
    seed: int | None
    experiment: str | None
    rollout_mse: dict[int, float]  # context size -> full-rollout MSE
    per_step: tuple[float, ...] | None = None
    point_to_mesh: float | None = None  # mean distance of observed points to the prediction
    encode_ms: dict[int, float] | None = None
    rollout_ms: float | None = None
    device: str | None = None
    n_params: int | None = None
    # (encoder, simulator, aux) parameter counts: what matches a peach-bench timing
    n_params_parts: tuple[int, int, int] | None = None
    base_scene: str = ""
    config_path: Path | None = None
    stability: Stability | None = None
    latents_path: Path | None = None
    steps: int | None = None  # optimiser steps trained
    qualitative_path: Path | None = None
    test_data: str | None = None  # content digest of the split it was tested on
    test_data_fields: dict[str, str] | None = field(default=None, compare=False, repr=False)
    latent_spread: float | None = None  # relative spread of the test tasks' latents
    variant: str = ""  # set by ``collect``, see ``assign_variants``
    # whether the variant's settings are the configs' current defaults (None: unknown)
    variant_default: bool | None = field(default=None, compare=False)
    # the flattened config (``a.b.c`` keys) without bookkeeping keys; None without a config
    settings: dict[str, object] | None = field(default=None, compare=False, repr=False)

    @property
    def run_dir(self) -> Path:
        return self.metrics_path.parent

    @property
    def key(self) -> GroupKey:
        return GroupKey(
            self.scene, self.method, self.aux, self.augment, self.size, self.steps, self.variant
        )

    @property
    def inference_ms(self) -> float | None:
        """Encoding the largest measured context plus one rollout (ms per trajectory)."""
        if not self.encode_ms or self.rollout_ms is None:
            return None
        return self.encode_ms[max(self.encode_ms)] + self.rollout_ms


@dataclass(frozen=True)
class Skipped:
    path: Path
    reason: str


@dataclass
class Collection:
    inputs: list[Path]
    runs: list[Run] = field(default_factory=list)
    skipped: list[Skipped] = field(default_factory=list)
    warnings: list[str] = field(default_factory=list)


def split_scene(scene: str, split: str | None) -> str:
    """The report's scene key: a run tested on another split than ``test`` is its own scene,
    ``"<scene> (<split>)"``, so it is never averaged with in-distribution runs."""
    return scene if split in (None, "test") else f"{scene} ({split})"


def is_run_pair(path: Path) -> bool:
    """``<name>.json`` with its run's config as ``<name>.yaml`` beside it: how the benchmark
    keeps runs (``docs/results/benchmark/<scene>/<method>_seed<k>.json``)."""
    return path.suffix == ".json" and path.with_suffix(".yaml").is_file()


def find_metrics_files(paths) -> list[Path]:
    """Every ``*metrics.json`` under ``paths``, and every ``<name>.json`` with a
    ``<name>.yaml`` beside it (sorted, each once).

    Raises :class:`ReportInputError` naming every path that does not exist or holds none.
    """
    found: dict[Path, None] = {}
    bad: list[str] = []
    for p in map(Path, paths):
        if not p.exists():
            bad.append(f"{p}: no such file or directory")
        elif p.is_file():
            if p.name.endswith(METRICS_SUFFIX) or is_run_pair(p):
                found.setdefault(p.resolve())
            else:
                bad.append(f"{p}: not a metrics file (its name must end in {METRICS_SUFFIX!r})")
        else:
            files = sorted(
                f
                for f in p.rglob("*.json")
                if f.is_file() and (f.name.endswith(METRICS_SUFFIX) or is_run_pair(f))
            )
            if not files:
                bad.append(f"{p}: holds no metrics.json (nor any *{METRICS_SUFFIX})")
            for f in files:
                found.setdefault(f.resolve())
    if bad:
        raise ReportInputError("; ".join(bad))
    return list(found)


def collect(paths) -> Collection:
    """Read every run under ``paths``; unreadable or incomplete files are listed as skipped."""
    paths = [Path(p) for p in paths]
    if not paths:
        raise ReportInputError("no run directory given")
    out = Collection(inputs=paths)
    for f in find_metrics_files(paths):
        result = load_run(f, out.warnings)
        (out.runs if isinstance(result, Run) else out.skipped).append(result)
    out.runs = assign_variants(out.runs)
    out.warnings.extend(mixed_test_data(out.runs))
    out.warnings.extend(constant_latents(out.runs))
    return out


def shown_path(p: Path) -> str:
    """``p`` relative to the working directory when it lies inside it, else absolute."""
    p = Path(p).absolute()
    try:
        return str(p.relative_to(Path.cwd()))
    except ValueError:
        return str(p)


def mixed_test_data(runs: list[Run]) -> list[str]:
    """One warning per scene whose runs were tested on different builds of its test data
    (their errors may differ for that reason alone); runs without a recorded digest are not
    judged."""
    by_scene: dict[str, dict[str, list[Run]]] = {}
    for r in runs:
        if r.test_data:
            by_scene.setdefault(r.scene, {}).setdefault(r.test_data, []).append(r)
    out = []
    for scene, builds in sorted(by_scene.items()):
        if len(builds) > 1:
            parts = "; ".join(
                f"{d[:12]}: " + ", ".join(sorted(shown_path(r.metrics_path) for r in rs))
                for d, rs in sorted(builds.items(), key=lambda kv: -len(kv[1]))
            )
            out.append(
                f"{scene}: runs were tested on {len(builds)} different builds of the test data, "
                f"whose errors may not be comparable ({parts}){_differing_fields(builds)}"
            )
    return out


# Below this relative spread over the test tasks a latent carries nothing of the task: a
# trained encoder that reads the material gives ~0.1-1, a collapsed one ~1e-6.
CONSTANT_LATENT = 1e-3


def constant_latents(runs: list[Run]) -> list[str]:
    """One warning listing the runs whose latent is the same for every test task (relative
    spread below ``CONSTANT_LATENT``): their encoder reads nothing of the context, so they
    measure the simulator without a material, like No Context."""
    flat = sorted(
        (r for r in runs if r.latent_spread is not None and r.latent_spread < CONSTANT_LATENT),
        key=lambda r: str(r.metrics_path),
    )
    if not flat:
        return []
    listed = ", ".join(f"{shown_path(r.metrics_path)} ({r.latent_spread:.1e})" for r in flat)
    return [
        f"{len(flat)} run(s) ended with the same latent for every test task (relative spread "
        f"over the test tasks below {CONSTANT_LATENT:g}): their encoder reads nothing of the "
        f"context: {listed}"
    ]


def _differing_fields(builds: dict[str, list[Run]]) -> str:
    """``"; the builds differ in: a, b"`` from the per-field digests, where every build has a
    run that recorded them; else ``""``."""
    per_build = []
    for rs in builds.values():
        recorded = next((r.test_data_fields for r in rs if r.test_data_fields), None)
        if recorded is None:
            return ""
        per_build.append(recorded)
    names = sorted(set().union(*per_build))
    differ = [n for n in names if len({b.get(n) for b in per_build}) > 1]
    return f"; the builds differ in: {', '.join(differ)}" if differ else ""


flatten_config = flatten


def _bookkeeping(key: str) -> bool:
    return any(key == b or key.startswith(b + ".") for b in BOOKKEEPING_KEYS)


_AUX_SCHEDULE_KEYS = frozenset(
    f"{section}{name}"
    for section in ("aux.", "sizes.aux_")
    for name in ("weight", "start_step", "ramp_steps")
)


def _settings(cfg: dict | None) -> dict[str, object] | None:
    if cfg is None:
        return None
    flat = {k: v for k, v in flatten_config(cfg).items() if not _bookkeeping(k)}
    for key, value in LEGACY_DEFAULTS.items():
        section = key.rsplit(".", 1)[0] + "."
        if key not in flat and any(k.startswith(section) for k in flat):
            flat[key] = value
    if not any(k.startswith("aux.losses.") for k in flat):
        # without an aux loss its weight and schedule change nothing: runs that differ only
        # there (a scene default changed for the methods that have one) are seeds of one group
        flat = {k: v for k, v in flat.items() if k not in _AUX_SCHEDULE_KEYS}
    return flat


def assign_variants(runs: list[Run]) -> list[Run]:
    """Runs with one group key whose configs differ in a setting other than the seed and
    bookkeeping (``BOOKKEEPING_KEYS``) get ``variant = "key=value, ..."`` naming those settings,
    so that they are not averaged as seeds.  Keys missing from a config (written by an older
    version) are not compared; a run without a readable config becomes "config unknown".
    A setting whose default has changed (``LEGACY_DEFAULTS``) is named as well wherever a run
    holds another value than the shipped configs, even in a group of its own, so that a
    result of an older default is not shown as the current one."""
    by: dict[GroupKey, list[int]] = defaultdict(list)
    for i, r in enumerate(runs):
        by[r.key].append(i)
    out = list(runs)
    for idx in by.values():
        flats = [runs[i].settings for i in idx]
        known = [f for f in flats if f is not None]
        differ: set[str] = set()
        if len(known) >= 2:
            common = set.intersection(*(set(f) for f in known))
            differ = {k for k in common if len({repr(f[k]) for f in known}) > 1}
        stale = {k for f in known for k in off_default(LEGACY_DEFAULTS, f)}
        keys = sorted(differ | stale)
        if not keys:
            continue
        for i, f in zip(idx, flats, strict=True):
            label = (
                "config unknown" if f is None else ", ".join(f"{k}={f[k]}" for k in keys if k in f)
            )
            out[i] = replace(runs[i], variant=label, variant_default=is_default(keys, f))
    return out


def config_path_for(metrics_path: Path) -> Path | None:
    """The run's resolved config next to its metrics file, if there is one."""
    d, name = metrics_path.parent, metrics_path.name
    if name == METRICS_SUFFIX:
        candidates = [d / "config.yaml", d / ".hydra" / "config.yaml"]
    elif not name.endswith(METRICS_SUFFIX):
        candidates = [metrics_path.with_suffix(".yaml")]
    else:
        candidates = [d / f"{name[: -len(METRICS_SUFFIX)]}config.yaml"]
    return next((c for c in candidates if c.is_file()), None)


def _sibling(metrics_path: Path, suffix: str) -> Path | None:
    """``<prefix><suffix>`` next to ``<prefix>metrics.json``, or ``<name>.<suffix>`` next to
    a ``<name>.json`` run pair, if there is one."""
    d, name = metrics_path.parent, metrics_path.name
    if name.endswith(METRICS_SUFFIX):
        f = d / f"{name[: -len(METRICS_SUFFIX)]}{suffix}"
    elif is_run_pair(metrics_path):
        f = d / f"{metrics_path.stem}.{suffix}"
    else:
        return None
    return f if f.is_file() else None


def latents_path_for(metrics_path: Path) -> Path | None:
    """``latents.npz`` next to ``metrics.json`` (``<prefix>latents.npz`` next to
    ``<prefix>metrics.json``), if there is one."""
    return _sibling(metrics_path, LATENTS_SUFFIX)


def qualitative_path_for(metrics_path: Path) -> Path | None:
    """``qualitative.npz`` next to ``metrics.json`` (``<prefix>qualitative.npz`` next to
    ``<prefix>metrics.json``), if there is one."""
    return _sibling(metrics_path, QUALITATIVE_SUFFIX)


def _get(d, *keys):
    for k in keys:
        if not isinstance(d, dict) or k not in d:
            return None
        d = d[k]
    return d


def _number(x) -> float | None:
    if isinstance(x, bool) or not isinstance(x, int | float):
        return None
    return float(x)


def _by_context(d) -> dict[int, float] | None:
    """``{"1": 0.1, "8": 0.2}`` -> ``{1: 0.1, 8: 0.2}``; None if it is not such a mapping."""
    if not isinstance(d, dict) or not d:
        return None
    out = {}
    for k, v in d.items():
        try:
            c = int(k)
        except (TypeError, ValueError):
            return None
        if _number(v) is None:
            return None
        out[c] = float(v)
    return dict(sorted(out.items()))


def _by_level(d) -> dict[float, float] | None:
    """``{"0.0": 0.1, "0.25": 0.2}`` -> ``{0.0: 0.1, 0.25: 0.2}``; None if it is not such a
    mapping (an empty mapping is ``{}``). Values may be NaN (a level where no rollout was
    finite)."""
    if not isinstance(d, dict):
        return None
    out = {}
    for k, v in d.items():
        try:
            level = float(k)
        except (TypeError, ValueError):
            return None
        if v is None:
            v = math.nan
        if _number(v) is None or not math.isfinite(level):
            return None
        out[level] = float(v)
    return dict(sorted(out.items()))


def _stability(block, path: Path, warnings: list[str]) -> Stability | None:
    """The ``stability`` block, or None when it is absent / null (older runs) or unusable."""
    if block is None:
        return None
    if not isinstance(block, dict):
        warnings.append(f"{path}: 'stability' is not an object; ignored")
        return None
    curves = {}
    for name in ("noise", "dropout"):
        curve = _by_level(block.get(name, {}))
        if curve is None:
            warnings.append(f"{path}: stability.{name} is not a mapping {{level: number}}; ignored")
            curve = {}
        curves[name] = curve
    div = _number(block.get("diverged_fraction"))
    if div is not None and not math.isfinite(div):
        div = None
    if div is None and not curves["noise"] and not curves["dropout"]:
        return None
    ctx = block.get("context_size")
    return Stability(
        diverged_fraction=div,
        noise=curves["noise"],
        dropout=curves["dropout"],
        context_size=ctx if isinstance(ctx, int) and not isinstance(ctx, bool) else None,
        diverge_factor=_number(block.get("diverge_factor")),
    )


def size_label(config: dict | None, metrics: dict) -> str:
    """``enc64-sim48x8`` from the widths the run used (encoder/simulator ``hparams``, which a
    ``model_size`` override sets, else the scene's ``sizes``), ``-t4`` appended for a simulator
    whose ``hparams`` hold ``time_patch`` 4; else ``preset-<name>``."""
    sizes = _get(config, "sizes")
    if isinstance(sizes, dict):
        enc_h = _get(config, "encoder", "hparams") or {}
        sim_h = _get(config, "simulator", "hparams") or {}
        enc = enc_h.get("token_dim", enc_h.get("width", sizes.get("encoder_width")))
        sim = sim_h.get("width", sizes.get("simulator_width"))
        blocks = sim_h.get("n_blocks", sizes.get("simulator_blocks"))
        patch = sim_h.get("time_patch")  # not the scene's: simulators without patches ignore it
        parts = []
        if enc is not None:
            parts.append(f"enc{enc}")
        if sim is not None:
            parts.append(f"sim{sim}" + (f"x{blocks}" if blocks is not None else ""))
        if isinstance(patch, int) and patch > 1:
            parts.append(f"t{patch}")
        if parts:
            return "-".join(parts)
    preset = metrics.get("preset") or _get(config, "preset", "name")
    return f"preset-{preset}" if preset else "default"


def _augment(config: dict | None, metrics: dict) -> bool | None:
    for v in (metrics.get("augment"), _get(config, "augment")):
        if isinstance(v, dict):
            v = v.get("enabled")
        if isinstance(v, bool):
            return v
    return None


def load_run(path: Path, warnings: list[str] | None = None) -> Run | Skipped:
    """One metrics file (and its config) as a :class:`Run`, or why it cannot be used."""
    warnings = [] if warnings is None else warnings
    try:
        m = json.loads(Path(path).read_text(encoding="utf-8"))
    except (OSError, UnicodeDecodeError, json.JSONDecodeError) as exc:
        return Skipped(path, f"unreadable JSON ({type(exc).__name__}: {exc})")
    if not isinstance(m, dict):
        return Skipped(path, f"unreadable JSON (top level is a {type(m).__name__}, not an object)")

    cfg_path = config_path_for(path)
    cfg = None
    if cfg_path is not None:
        try:
            cfg = yaml.safe_load(cfg_path.read_text(encoding="utf-8"))
        except (OSError, UnicodeDecodeError, yaml.YAMLError) as exc:
            warnings.append(f"{cfg_path}: unreadable config ignored ({type(exc).__name__})")
        if not isinstance(cfg, dict):
            cfg, cfg_path = None, None

    scene = m.get("scene") or _get(cfg, "scene", "name")
    method = m.get("method") or _get(cfg, "method_name")
    rollout = _get(m, "test", "rollout_mse")
    missing = [k for k, v in (("scene", scene), ("method", method)) if not isinstance(v, str)]
    if rollout is None:
        missing.append("test.rollout_mse")
    if missing:
        return Skipped(path, "missing keys: " + ", ".join(missing))
    mse = _by_context(rollout)
    if mse is None:
        return Skipped(path, "test.rollout_mse is not a mapping {context size: number}")

    per_step = _get(m, "test", "rollout_mse_per_step")
    if isinstance(per_step, list) and per_step and all(_number(v) is not None for v in per_step):
        per_step = tuple(float(v) for v in per_step)
    else:
        per_step = None

    p2m = _number(_get(m, "test", "point_to_mesh", "mean"))

    speed = m.get("speed") if isinstance(m.get("speed"), dict) else {}
    encode_ms = _by_context(speed.get("encode_ms"))
    rollout_ms = _number(speed.get("rollout_ms"))

    split = m.get("test_split")
    scene_key = split_scene(scene, split)
    aux = m.get("aux") or _get(cfg, "aux", "name") or "n/a"
    seed = m.get("seed", _get(cfg, "seed"))
    n_params = _number(_get(m, "n_params", "total"))
    parts = [_get(m, "n_params", k) for k in ("encoder", "simulator", "aux")]
    parts = tuple(parts) if all(isinstance(x, int) for x in parts) else None
    steps = _get(m, "train", "steps")
    digest = _get(m, "data", split or "test", "sha256")
    fields = _get(m, "data", split or "test", "fields")
    spread = _number(_get(m, "test", "latent_spread", "relative"))
    latents_path = latents_path_for(Path(path))
    if spread is None and latents_path is not None:  # recorded before metrics.json held it
        lat = load_latents(latents_path)
        spread = latent_spread(lat.latents)["relative"] if isinstance(lat, Latents) else None
    return Run(
        metrics_path=Path(path),
        scene=scene_key,
        method=method,
        aux=str(aux),
        augment=_augment(cfg, m),
        size=size_label(cfg, m),
        seed=seed if isinstance(seed, int) and not isinstance(seed, bool) else None,
        experiment=_get(cfg, "experiment_name"),
        rollout_mse=mse,
        per_step=per_step,
        point_to_mesh=p2m if p2m is not None and math.isfinite(p2m) else None,
        encode_ms=encode_ms,
        rollout_ms=rollout_ms,
        device=speed.get("device") if isinstance(speed.get("device"), str) else None,
        n_params=int(n_params) if n_params is not None and math.isfinite(n_params) else None,
        n_params_parts=parts,
        base_scene=scene,
        config_path=cfg_path,
        settings=_settings(cfg),
        stability=_stability(m.get("stability"), Path(path), warnings),
        latents_path=latents_path,
        steps=steps if isinstance(steps, int) and not isinstance(steps, bool) else None,
        qualitative_path=qualitative_path_for(Path(path)),
        test_data=digest if isinstance(digest, str) else None,
        test_data_fields=fields if isinstance(fields, dict) else None,
        latent_spread=spread if spread is not None and math.isfinite(spread) else None,
    )
