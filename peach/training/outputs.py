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
from peach.latent_spread import latent_spread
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
    data_records: dict[str, dict] | None = None,
) -> dict:
    """The ``metrics.json`` document; ``identity`` holds scene, method, components, seed,
    preset and run name. ``"test"`` is the contract's key: an OOD-only dataset reports its
    ``test_ood`` split there. ``data_records`` are the splits'
    :func:`peach.data.verify.verify_file` records: ``"data"`` holds each split's content
    digest and one per field, so that runs tested on different builds of a dataset can be
    told apart; ``"environment"`` what this process ran with and what each split was
    generated with."""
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
            s: {"sha256": r["sha256"], "fields": r["field_sha256"]}
            for s, r in (data_records or {}).items()
        },
        "environment": {
            "run": environment(),
            "data": {s: r["environment"] for s, r in (data_records or {}).items()},
        },
    }


def write_outputs(run_dir: Path, metrics: dict, model, data: EpisodeDataModule) -> None:
    """``latents.npz`` (methods with a latent; their spread over the test tasks goes into
    ``metrics["test"]["latent_spread"]``), ``qualitative.npz`` and, last, ``metrics.json``."""
    test = data.datasets[data.eval_splits[0]]
    latents = task_latents(model, test, data.n_ctx_max)
    if latents is not None:
        metrics["test"]["latent_spread"] = latent_spread(latents["latents"])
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
    if "latent_spread" in metrics["test"]:
        values["test/latent_spread"] = metrics["test"]["latent_spread"]["relative"]
    for lg in loggers:
        lg.log_metrics(values, step=step)
        lg.finalize("success")
