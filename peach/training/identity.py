"""One run directory per configuration: its name, and the check made before reusing it.

The default directory name is readable (``<method>_aux-<aux>_seed<seed>``) plus a suffix for
any other command-line override (``run_suffix``), so ``encoder=my_plugin`` or
``trainer.lr=3e-3`` never lands in the plain method's directory.  A name cannot see edited
YAML defaults, so the saved ``config.yaml`` is compared too before a finished run is skipped
or a killed one resumed (``config_differences``).
"""

from __future__ import annotations

import hashlib
import json
import re
from pathlib import Path

import yaml

from peach.errors import ConfigError
from peach.io import atomic_write_text

# settings that change where or how fast a run works, never what it computes
RESULT_NEUTRAL_KEYS = (
    "jobs",
    "data_jobs",
    "num_threads",
    "data_dir",
    "skip_existing",
    "ckpt_path",
    "experiment_name",
    "hydra",
    "logger",
    "trainer.progress",
    "trainer.checkpoint_every",  # resume is faithful, so where it could resume is not a result
    "resume",
    "method_style",  # how reports draw the method
)
# settings added after runs were saved, with the value that reproduces what such a run did:
# a saved config without the key counts as holding this value
ADDED_DEFAULTS: dict[str, object] = {
    "trainer.strategy": "auto",
    "trainer.num_nodes": 1,
    "simulator.hparams.latent_init": "default",
    "encoder.hparams.points_per_frame": None,
    "encoder.hparams.centre_ratio": None,
    "encoder.hparams.position_features": False,
    "encoder.hparams.displacement_scale": 1.0,
    "encoder.hparams.position_encoding": None,
}
# the raw size tables: their effect is the resolved ``sizes`` node, which is compared
DERIVED_KEYS = ("scene.sizes", "preset.sizes")
# already spelled out in the readable part of the name
_NAMED_KEYS = ("method", "aux", "seed", "scene")
_READABLE = re.compile(r"^[A-Za-z0-9_.=,+\-]{1,80}$")


def _neutral(key: str, keys: tuple[str, ...] = RESULT_NEUTRAL_KEYS) -> bool:
    return any(key == k or key.startswith(k + ".") for k in keys)


def run_suffix(override_dirname: str) -> str:
    """``""`` for a run of defaults, else ``_<overrides>`` when short, ``_cfg-<hash>`` when not.

    ``override_dirname`` is Hydra's ``key=value,key=value`` list of the command line's
    overrides (sorted, without ``hydra.job.config.override_dirname.exclude_keys``).
    """
    items = [
        it
        for it in override_dirname.split(",")
        if it and not _neutral(it.split("=", 1)[0].lstrip("+~"), _NAMED_KEYS)
    ]
    if not items:
        return ""
    text = ",".join(items)
    if _READABLE.match(text):
        return "_" + text
    return "_cfg-" + hashlib.sha1(text.encode()).hexdigest()[:8]


def flatten(d: dict, prefix: str = "") -> dict[str, object]:
    """A nested config as ``{"dotted.key": leaf value}``."""
    out: dict[str, object] = {}
    for k, v in d.items():
        key = f"{prefix}{k}"
        if isinstance(v, dict):
            out.update(flatten(v, key + "."))
        else:
            out[key] = v
    return out


def config_differences(saved: dict, now: dict, limit: int | None = 5) -> list[str]:
    """``"key: saved X, now Y"`` for each result-relevant setting where the configs differ."""
    skip = (*RESULT_NEUTRAL_KEYS, *DERIVED_KEYS)
    b = {k: v for k, v in flatten(now).items() if not _neutral(k, skip)}
    a = {k: v for k, v in ADDED_DEFAULTS.items() if k in b}
    a |= {k: v for k, v in flatten(saved).items() if not _neutral(k, skip)}
    keys = [k for k in sorted(set(a) | set(b)) if a.get(k, "<unset>") != b.get(k, "<unset>")]
    return [
        f"{k}: saved {a.get(k, '<unset>')!r}, now {b.get(k, '<unset>')!r}" for k in keys[:limit]
    ]


def saved_config(run_dir: Path) -> dict | None:
    path = Path(run_dir) / "config.yaml"
    if not path.exists():
        return None
    try:
        cfg = yaml.safe_load(path.read_text())
    except yaml.YAMLError as exc:
        raise ConfigError(f"{path}: not readable YAML ({exc}); delete the run directory") from None
    if not isinstance(cfg, dict):
        raise ConfigError(f"{path}: not a mapping; delete the run directory to retrain it")
    return cfg


def check_same_config(run_dir: Path, now: dict) -> None:
    """Refuse to reuse ``run_dir`` when its saved config is not ``now``, naming the settings."""
    saved = saved_config(run_dir)
    if saved is None:
        return
    diff = config_differences(saved, now)
    if diff:
        raise ConfigError(
            f"{run_dir} holds a run of another configuration ({'; '.join(diff)}); choose "
            "another directory (experiment_name=, hydra.run.dir=) or delete it to retrain"
        )


DATA_FILE = "data.json"  # beside config.yaml: the content digest of every split it trained on


def check_same_data(run_dir: Path, digests: dict[str, str], resuming: bool) -> None:
    """Keep ``digests`` (split -> content digest) in ``run_dir``; a resumed run whose data
    changed since it started is refused, since its checkpoint learnt from other data than it
    would continue and be tested on (data regenerated on another machine or by another
    version, or edited)."""
    path = run_dir / DATA_FILE
    if resuming and path.is_file():
        try:
            saved = json.loads(path.read_text(encoding="utf-8"))
        except (OSError, UnicodeDecodeError, json.JSONDecodeError):
            saved = None
        if isinstance(saved, dict):
            changed = [
                f"{s}: {str(saved.get(s))[:12]} -> {str(digests.get(s))[:12]}"
                for s in sorted(set(saved) | set(digests))
                if saved.get(s) != digests.get(s)
            ]
            if changed:
                raise ConfigError(
                    f"{run_dir}: the data changed since this run started "
                    f"({'; '.join(changed)}; {path} holds the digests it started with); "
                    "restore that data, or pass resume=false to train the run afresh"
                )
    atomic_write_text(path, json.dumps(digests, indent=2) + "\n")
