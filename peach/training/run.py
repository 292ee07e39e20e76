"""One training run from a resolved config: plan (skip, resume or start), data, model, fit,
test, result files. Each stage has its own module: ``datamodule``, ``trainer``, ``loggers``,
``outputs``."""

from __future__ import annotations

import json
import logging
import time
import warnings
from dataclasses import dataclass
from pathlib import Path

import torch
from omegaconf import DictConfig, OmegaConf

from peach.data.normalize import Stats
from peach.errors import ConfigError
from peach.interfaces import ModelSpec
from peach.io import atomic_write_text
from peach.training.datamodule import EpisodeDataModule
from peach.training.loggers import build_loggers
from peach.training.module import PeachModule
from peach.training.outputs import evaluate_run, log_test_metrics, run_metrics, write_outputs
from peach.training.trainer import build_trainer, global_rank

log = logging.getLogger("peach")


def model_config(cfg: DictConfig) -> dict:
    def plain(node):
        return OmegaConf.to_container(node, resolve=True)

    # aux.weight rescales every aux loss at once: a scene can soften the aux pull on the
    # encoder without restating each loss's scale
    weight = float(cfg.aux.get("weight", 1.0))
    aux = {
        name: {**kw, "scale": weight * kw["scale"]} for name, kw in plain(cfg.aux.losses).items()
    }
    return {
        "encoder": plain(cfg.encoder),
        "aggregator": plain(cfg.aggregator),
        "simulator": plain(cfg.simulator),
        "aux": aux,
    }


def run_identity(cfg: DictConfig, run_name: str) -> dict:
    """What a run is, as ``metrics.json`` and the logger tags name it."""
    return {
        "scene": str(cfg.scene.name),
        "method": effective_method(cfg),
        "encoder": str(cfg.encoder.name),
        "aggregator": str(cfg.aggregator.name),
        "simulator": str(cfg.simulator.name),
        "aux": str(cfg.aux.name),
        "seed": int(cfg.seed),
        "preset": str(cfg.preset.name),
        "run": run_name,
    }


def effective_method(cfg: DictConfig) -> str:
    """``method_name``, or ``<method>+encoder=<name>`` (and/or simulator) where the command line
    swapped the component that defines the method, so metrics never claim a method that did
    not run."""
    from peach.methods import method

    name = str(cfg.method_name)
    declared = method(name).components if method(name) else {}
    swapped = [
        f"{g}={cfg[g].name}"
        for g in ("encoder", "simulator")
        if g in declared and str(cfg[g].name) != declared[g]
    ]
    return "+".join([name, *swapped])


def check_components(cfg: DictConfig) -> None:
    """Refuse an encoder/aux pairing that cannot train, before any data is generated or read
    (the encoder's class attributes tell; ``PeachModule`` checks the built model again)."""
    from peach.registry import AUX_LOSSES, ENCODERS
    from peach.training.module import aux_mismatch

    name = str(cfg.encoder.name)
    enc = ENCODERS.get(name)  # an unknown name lists the registered ones
    has_latent = getattr(enc, "consumes", "points") != "none"
    for aux in cfg.aux.losses or {}:
        problem = aux_mismatch(str(aux), AUX_LOSSES.get(str(aux)), enc, name, has_latent)
        if problem:
            raise ConfigError(f"aux={cfg.aux.name}: {problem}")


@dataclass(frozen=True)
class RunPlan:
    """What to do in a run directory: ``"skip"`` (finished, same config), ``"resume"`` from
    ``checkpoint``, or ``"fresh"``."""

    action: str
    checkpoint: Path | None = None
    step: int | None = None


def plan_run(cfg: DictConfig, run_dir: str | Path) -> RunPlan:
    """Decide from what ``run_dir`` holds, refusing a directory of another configuration.

    Raises ``ConfigError``/``CheckpointError`` before anything in ``run_dir`` is touched.
    """
    from peach.settings import check_train
    from peach.training.checkpoint import LAST, checkpoint_step, verify_checkpoint
    from peach.training.identity import check_same_config

    run_dir = Path(run_dir)
    now = OmegaConf.to_container(cfg, resolve=True)
    check_train(now)
    check_components(cfg)
    if cfg.ckpt_path is not None:  # an explicit checkpoint wins over the directory's own
        path = verify_checkpoint(str(cfg.ckpt_path))
        return RunPlan("resume", path, checkpoint_step(path))
    check_same_config(run_dir, now)
    if (run_dir / "metrics.json").exists() and cfg.skip_existing:
        return RunPlan("skip")
    last = run_dir / "checkpoints" / LAST
    if last.exists() and cfg.get("resume", True) and not (run_dir / "metrics.json").exists():
        verify_checkpoint(last, option="the run's last checkpoint")
        # at max_steps too: a run killed while testing goes straight back to testing
        return RunPlan("resume", last, checkpoint_step(last))
    return RunPlan("fresh")


def _clear_outputs(run_dir: Path) -> None:
    """A fresh start removes the checkpoints and CSV history of an earlier attempt (the same
    configuration, checked by ``plan_run``), so the documented names hold this run's files."""
    import shutil

    for sub in ("checkpoints", "csv"):
        shutil.rmtree(run_dir / sub, ignore_errors=True)


def _build_model(cfg: DictConfig, spec: ModelSpec, stats: Stats) -> PeachModule:
    tr = cfg.trainer
    return PeachModule(
        model_cfg=model_config(cfg),
        spec=spec.__dict__,
        stats=stats.to_dict(),
        optim={
            "lr": float(tr.lr),
            "weight_decay": float(tr.weight_decay),
            "max_steps": int(tr.max_steps),
            "lr_schedule": str(tr.lr_schedule),
            "aux_start_step": int(cfg.aux.get("start_step", 0)),
            "aux_ramp_steps": int(cfg.aux.get("ramp_steps", 0)),
        },
        detect_nan=bool(tr.detect_nan),
        augment=OmegaConf.to_container(cfg.augment, resolve=True),
    )


def train_and_evaluate(cfg: DictConfig, run_dir: str | Path, plan: RunPlan | None = None) -> dict:
    """Train (or resume, as ``plan`` says) and test one run; writes ``metrics.json`` last.

    Under data parallelism every process trains; the first one tests and writes the files and
    returns the metrics, the others return ``{}``."""
    import lightning as L

    from peach.heap import reuse_freed_memory
    from peach.training.checkpoint import PeriodicCheckpoint, load_checkpoint
    from peach.training.identity import check_same_data

    run_dir = Path(run_dir)
    plan = plan or plan_run(cfg, run_dir)
    if plan.action == "skip":
        return json.loads((run_dir / "metrics.json").read_text())
    # data parallel: the first process alone writes the run directory
    lead = global_rank(cfg) == 0
    if plan.action == "fresh" and lead:
        _clear_outputs(run_dir)
    run_dir.mkdir(parents=True, exist_ok=True)
    torch.set_num_threads(int(cfg.num_threads))
    # validation rollouts and backward passes allocate large tensors at every step: warm
    # heap pages instead of fresh, page-faulting mmap regions (PEACH_HEAP=system declines)
    reuse_freed_memory()
    L.seed_everything(int(cfg.seed), workers=True, verbose=False)
    if lead:
        atomic_write_text(run_dir / "config.yaml", OmegaConf.to_yaml(cfg, resolve=True))

    data = EpisodeDataModule(cfg)
    if lead:
        check_same_data(run_dir, data.data_digests, resuming=plan.action == "resume")
    model = _build_model(cfg, data.spec, data.stats)
    data.build_datasets("sdf" in model.aux, model.encoder.consumes == "mesh")
    identity = run_identity(cfg, run_dir.name)
    tag_keys = ("method", "aux", "seed", "scene", "preset", "encoder", "simulator")
    tags = {k: identity[k] for k in tag_keys}
    resume_step = plan.step if plan.action == "resume" else None
    loggers = build_loggers(cfg, run_dir, tags, resume_step) if lead else []
    trainer, best_ckpt = build_trainer(cfg, run_dir, loggers)
    if resume_step is not None:
        log.info("resuming %s from %s (step %d)", run_dir, plan.checkpoint, plan.step)
        data.start_step = resume_step
    # deterministic=True also makes torch fill every new tensor with NaN, a guard for kernels
    # that read memory they never wrote; ours do not, and the fill costs 4-16 % of a CPU step
    # (benchmarks/baselines_smoke.py --deterministic [--nan-fill]).
    fill = torch.utils.deterministic.fill_uninitialized_memory
    torch.utils.deterministic.fill_uninitialized_memory = False
    try:
        t0 = time.perf_counter()
        ckpt = str(plan.checkpoint) if plan.checkpoint else None
        with warnings.catch_warnings():
            # Lightning cannot see that the episode sampler continues mid-epoch by itself
            # (``start_step``), so it warns that a resumed run may be unreliable; it is not
            warnings.filterwarnings("ignore", message=r".*dataloader is not resumable")
            trainer.fit(model, datamodule=data, ckpt_path=ckpt)
        wall = time.perf_counter() - t0
        if not trainer.is_global_zero:
            return {}  # the first process tests the model and writes the run's files
        clock = next((c for c in trainer.callbacks if isinstance(c, PeriodicCheckpoint)), None)
        best = best_ckpt.best_model_path
        if best:
            model.load_state_dict(load_checkpoint(best, "best checkpoint")["state_dict"])
        model.to(trainer.strategy.root_device)
        train = {
            "steps": int(trainer.global_step),
            "wall_s": round(wall if clock is None else clock.train_seconds(), 2),  # all segments
            "segment_wall_s": round(wall, 2),
            "resumed_from_step": resume_step,
        }
        evaluation = evaluate_run(cfg, model, data)
        best_rel = str(Path(best).relative_to(run_dir)) if best else None
        metrics = run_metrics(
            identity, model, train, evaluation, data.eval_splits, best_rel, data.data_records
        )
        write_outputs(run_dir, metrics, model, data)
        log_test_metrics(loggers, metrics, data.n_ctx_max, trainer.global_step)
    finally:
        torch.utils.deterministic.fill_uninitialized_memory = fill
        if cfg.logger.wandb:
            import wandb

            wandb.finish()
    return metrics
