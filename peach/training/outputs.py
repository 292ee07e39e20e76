"""After training: test the best weights and write the run's result files.

``metrics.json`` (the contract in docs/training.md) is written last, so its presence marks a
finished run; ``latents.npz`` and ``qualitative.npz`` feed the report's latent-space and
qualitative panels.
"""

from __future__ import annotations

import json
from pathlib import Path

import numpy as np
from omegaconf import DictConfig

from peach.environment import environment
from peach.io import atomic_write, atomic_write_text
from peach.training.datamodule import EpisodeDataModule
from peach.training.evaluate import (
    evaluate,
    measure_speed,
    qualitative_sample,
    stability,
    task_latents,
)


def evaluate_run(cfg: DictConfig, model, data: EpisodeDataModule) -> dict:
    """Rollout MSE per context size and point-to-mesh distance on every test split, speed and
    (if asked) stability."""
    tr = cfg.trainer
    splits = data.eval_splits
    results = {
        s: evaluate(
            model,
            data.datasets[s],
            list(tr.test_context_sizes),
            batch_size=int(tr.batch_size),
            max_targets=tr.max_test_targets,
            n_context_max=data.n_ctx_max,
            progress=bool(tr.progress),
            surface=True,  # the surface error a depth sensor would see
        )
        for s in splits
    }
    first = data.datasets[splits[0]]
    robust = (
        stability(
            model,
            first,
            data.n_ctx_max,
            batch_size=int(tr.batch_size),
            max_targets=tr.max_test_targets,
            seed=int(cfg.seed),
        )
        if tr.stability
        else None
    )
    return {
        "results": results,
        "speed": measure_speed(model, first, [1, data.n_ctx_max]),
        "stability": robust,
    }


def run_metrics(
    identity: dict,
    model,
    train: dict,
    evaluation: dict,
    splits: list[str],
    best_checkpoint: str | None,
    data_digests: dict[str, str] | None = None,
    data_environments: dict[str, str | None] | None = None,
    data_fields: dict[str, dict[str, str]] | None = None,
) -> dict:
    """The ``metrics.json`` document; ``identity`` holds scene, method, components, seed,
    preset and run name. ``"test"`` is the contract's key: an OOD-only dataset reports its
    ``test_ood`` split there. ``"data"`` holds each split's content digest (and, with
    ``data_fields``, one per field), so that runs tested on different builds of a dataset
    can be told apart; ``"environment"`` what this
    process ran with and (``data_environments``: each split's ``environment`` attribute, a
    JSON string or None for older files) what each split was generated with."""
    results = evaluation["results"]
    return {
        **identity,
        "n_params": model.n_params(),
        "train": train,
        "test": results[splits[0]],
        "test_split": splits[0],
        **{s: results[s] for s in splits[1:]},
        "speed": evaluation["speed"],
        "stability": evaluation["stability"],
        "best_checkpoint": best_checkpoint,
        "data": {
            s: {"sha256": d, **({"fields": data_fields[s]} if s in (data_fields or {}) else {})}
            for s, d in (data_digests or {}).items()
        },
        "environment": {
            "run": environment(),
            "data": {s: json.loads(e) if e else None for s, e in (data_environments or {}).items()},
        },
    }


def write_outputs(run_dir: Path, metrics: dict, model, data: EpisodeDataModule) -> None:
    """``latents.npz`` (methods with a latent), ``qualitative.npz`` and, last, ``metrics.json``."""
    test = data.datasets[data.eval_splits[0]]
    latents = task_latents(model, test, data.n_ctx_max)
    if latents is not None:
        names = np.array(data.param_names)
        atomic_write(run_dir / "latents.npz", lambda p: np.savez(p, param_names=names, **latents))
    sample = qualitative_sample(model, test, data.n_ctx_max)  # one test rollout, world units
    atomic_write(run_dir / "qualitative.npz", lambda p: np.savez(p, **sample))
    atomic_write_text(run_dir / "metrics.json", json.dumps(metrics, indent=2))


def log_test_metrics(loggers: list, metrics: dict, n_ctx_max: int, step: int) -> None:
    """The test numbers into every logger (dashboards show them beside the training curves)."""
    speed = metrics["speed"]
    values = {f"test/rollout_mse_C{c}": v for c, v in metrics["test"]["rollout_mse"].items()}
    values |= {
        f"test/encode_ms_C{n_ctx_max}": speed["encode_ms"][str(n_ctx_max)],
        "test/rollout_ms": speed["rollout_ms"],
    }
    for lg in loggers:
        lg.log_metrics(values, step=step)
        lg.finalize("success")
