"""One training run from a resolved config: data, model, fit, test, ``metrics.json``."""

from __future__ import annotations

import json
import logging
import os
import time
from dataclasses import dataclass
from pathlib import Path

import numpy as np
import torch
from omegaconf import DictConfig, OmegaConf

from peach.data.dataset import EpisodeDataset, EpisodeSampler, TaskStore, collate, eval_episodes
from peach.data.format import split_path
from peach.data.normalize import Stats, compute_stats
from peach.errors import ConfigError
from peach.interfaces import ModelSpec
from peach.registry import SCENES
from peach.training.ema import ema_callback
from peach.training.evaluate import (
    evaluate,
    measure_speed,
    qualitative_sample,
    stability,
    task_latents,
)
from peach.training.module import PeachModule

log = logging.getLogger("peach")


def atomic_write_text(path: Path, text: str) -> None:
    tmp = path.with_name(path.name + ".tmp")
    tmp.write_text(text)
    os.replace(tmp, path)


def ensure_data(cfg: DictConfig) -> dict[str, Path]:
    """Paths of every split of the configured dataset, generating it when any is missing."""
    scene, preset = str(cfg.scene.name), str(cfg.preset.data)
    splits = list(SCENES.get(scene)().preset(preset).tasks)  # unknown names list the choices
    paths = {s: split_path(cfg.data_dir, scene, preset, s) for s in splits}
    if not all(p.exists() for p in paths.values()):
        from peach.data.generate import generate

        log.info("building missing data: %s/%s in %s", scene, preset, cfg.data_dir)
        generate(
            scene,
            preset,
            cfg.data_dir,
            seed=int(cfg.get("data_seed", 0)),
            jobs=int(cfg.data_jobs),
            progress=bool(cfg.trainer.progress),
            log=log.info,
        )
    for need in ("train", "val"):
        if need not in paths:
            raise ConfigError(f"dataset preset {preset!r} of {scene!r} has no {need!r} split")
    if not {"test", "test_ood"} & set(paths):
        raise ConfigError(f"dataset preset {preset!r} of {scene!r} has no test split")
    return paths


def _log_params(scene: str) -> tuple[str, ...]:
    """The scene's log-normalised parameters (none when the scene is not registered here)."""
    from peach.registry import SCENES

    return tuple(getattr(SCENES.get(scene), "log_params", ())) if scene in SCENES else ()


def model_spec(cfg: DictConfig, store: TaskStore, stats: Stats) -> ModelSpec:
    rec = store.traj(0, 0)
    return ModelSpec(
        dim=int(store.attrs["dim"]),
        n_params=len(store.attrs["param_names"]),
        n_frames=rec["mesh_pos"].shape[0],
        n_observed=rec["pc_pos"].shape[0],
        n_points=rec["pc_pos"].shape[1],
        latent_dim=int(cfg.sizes.latent_dim),
        has_load="node_load" in rec,
        disp_scale=float(stats.disp_scale),
        point_spacing=stats.point_spacing,
    )


def model_config(cfg: DictConfig) -> dict:
    def plain(node):
        return OmegaConf.to_container(node, resolve=True)

    return {
        "encoder": plain(cfg.encoder),
        "aggregator": plain(cfg.aggregator),
        "simulator": plain(cfg.simulator),
        "aux": plain(cfg.aux.losses),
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


def _read_csv_history(path: Path, before_step: int) -> tuple[list[str], list[dict]]:
    """Header and rows of a CSV log written before ``before_step`` (what a resume keeps)."""
    import csv

    if not path.exists():
        return [], []
    with path.open(newline="") as f:
        reader = csv.DictReader(f)
        rows = [r for r in reader if r.get("step") and int(float(r["step"])) < before_step]
        return list(reader.fieldnames or []), rows


def _loggers(cfg: DictConfig, run_dir: Path, tags: dict, resume_step: int | None = None):
    from lightning.pytorch.loggers import CSVLogger

    loggers = []
    if cfg.logger.csv:
        csv_logger = CSVLogger(save_dir=str(run_dir), name="csv", version="")
        fields, rows = (
            _read_csv_history(Path(csv_logger.log_dir) / "metrics.csv", resume_step)
            if resume_step is not None
            else ([], [])
        )
        writer = csv_logger.experiment  # creating the writer deletes the old file
        if rows:  # a resumed run continues the history instead of starting it over
            import csv

            with open(writer.metrics_file_path, "w", newline="") as f:
                w = csv.DictWriter(f, fieldnames=fields)
                w.writeheader()
                w.writerows(rows)
            writer.metrics_keys = sorted(fields)
        loggers.append(csv_logger)
    if cfg.logger.wandb:
        mode = os.environ.get("WANDB_MODE", "offline")
        if mode not in ("online", "disabled"):
            os.environ["WANDB_MODE"] = mode = "offline"  # never touch the network unasked
        from lightning.pytorch.loggers import WandbLogger

        # one wandb run per run directory: a resumed run continues it
        id_file = run_dir / "wandb_id.txt"
        if resume_step is None or not id_file.exists():
            import uuid

            atomic_write_text(id_file, uuid.uuid4().hex[:12])
        loggers.append(
            WandbLogger(
                project=str(cfg.logger.project),
                entity=cfg.logger.entity,
                save_dir=str(run_dir),
                offline=mode != "online",
                group=str(cfg.experiment_name),
                name=run_dir.name,
                id=id_file.read_text().strip(),
                resume="allow",
                tags=[f"{k}:{v}" for k, v in tags.items()],
                config=OmegaConf.to_container(cfg, resolve=True),
                job_type="train",
            )
        )
    return loggers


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


def verify_splits(paths: dict[str, Path], scene: str, dim: int, preset: str) -> None:
    """Read and check every split before training, so a corrupt test file is found now, not
    after hours of training (``peach.data.verify``)."""
    from peach.data.verify import verify_file

    for path in paths.values():
        info = verify_file(path, scene=scene, dim=dim, preset=preset)
        if not info["checksummed"]:
            log.warning(
                "%s has no checksums (written by an older peach-data): corruption "
                "inside it cannot be detected; regenerate it to add them",
                path,
            )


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
        },
        detect_nan=bool(tr.detect_nan),
        augment=OmegaConf.to_container(cfg.augment, resolve=True),
    )


def _loaders(cfg: DictConfig, stores: dict, datasets: dict, n_ctx_max: int):
    tr = cfg.trainer
    train = torch.utils.data.DataLoader(
        datasets["train"],
        batch_sampler=EpisodeSampler(
            stores["train"],
            int(tr.batch_size),
            int(tr.context_min),
            int(tr.context_max),
            int(cfg.seed),
            int(tr.get("targets_per_task", 1)),
        ),
        collate_fn=collate,
        num_workers=int(tr.num_workers),
    )
    val_eps = eval_episodes(stores["val"], n_ctx_max, n_ctx_max, tr.max_val_targets)
    bs = int(tr.batch_size)
    val = torch.utils.data.DataLoader(
        datasets["val"],
        batch_sampler=[val_eps[k : k + bs] for k in range(0, len(val_eps), bs)],
        collate_fn=collate,
    )
    return train, val


def _trainer(cfg: DictConfig, run_dir: Path, loggers: list):
    """The Lightning trainer with the best-on-validation checkpoint, ``last.ckpt`` on a fixed
    cadence, per-step seeding, the weight average and the progress bar."""
    import lightning as L
    from lightning.pytorch.callbacks import ModelCheckpoint, RichProgressBar

    from peach.training.checkpoint import AtomicCheckpointIO, PeriodicCheckpoint
    from peach.training.step_seed import StepSeed

    tr = cfg.trainer
    best = ModelCheckpoint(
        dirpath=str(run_dir / "checkpoints"),
        filename="best",
        monitor="val/rollout_mse",
        mode="min",
        save_top_k=1,
        save_last=False,
        enable_version_counter=False,  # overwrite: checkpoints/best.ckpt is the documented name
    )
    callbacks = [StepSeed(int(cfg.seed)), best]
    ema = ema_callback(tr.get("ema_decay"))
    if ema is not None:
        callbacks.append(ema)
    if tr.progress:
        callbacks.append(RichProgressBar())
    # last, so that the weight average it saves includes this step's update
    every = tr.get("checkpoint_every") or tr.val_every
    callbacks.append(PeriodicCheckpoint(run_dir / "checkpoints", int(every)))
    trainer = L.Trainer(
        max_steps=int(tr.max_steps),
        val_check_interval=int(tr.val_every),
        check_val_every_n_epoch=None,
        num_sanity_val_steps=0,
        accelerator=str(tr.accelerator),
        devices=tr.devices,
        precision=tr.precision,
        gradient_clip_val=float(tr.grad_clip),
        callbacks=callbacks,
        logger=loggers or False,
        enable_progress_bar=bool(tr.progress),
        default_root_dir=str(run_dir),
        use_distributed_sampler=False,
        deterministic=True,
        log_every_n_steps=10,
        enable_model_summary=False,
        plugins=[AtomicCheckpointIO()],
    )
    return trainer, best


def _evaluate_run(cfg: DictConfig, model, datasets: dict, eval_splits: list[str], n_ctx_max: int):
    tr = cfg.trainer
    results = {
        s: evaluate(
            model,
            datasets[s],
            list(tr.test_context_sizes),
            batch_size=int(tr.batch_size),
            max_targets=tr.max_test_targets,
            n_context_max=n_ctx_max,
            progress=bool(tr.progress),
        )
        for s in eval_splits
    }
    speed = measure_speed(model, datasets[eval_splits[0]], [1, n_ctx_max])
    robust = (
        stability(
            model,
            datasets[eval_splits[0]],
            n_ctx_max,
            batch_size=int(tr.batch_size),
            max_targets=tr.max_test_targets,
            seed=int(cfg.seed),
        )
        if tr.stability
        else None
    )
    return results, speed, robust


def train_and_evaluate(cfg: DictConfig, run_dir: str | Path, plan: RunPlan | None = None) -> dict:
    """Train (or resume, as ``plan`` says) and test one run; writes ``metrics.json`` last."""
    import lightning as L

    from peach.training.checkpoint import PeriodicCheckpoint, load_checkpoint

    run_dir = Path(run_dir)
    plan = plan or plan_run(cfg, run_dir)
    if plan.action == "skip":
        return json.loads((run_dir / "metrics.json").read_text())
    if plan.action == "fresh":
        _clear_outputs(run_dir)
    run_dir.mkdir(parents=True, exist_ok=True)
    torch.set_num_threads(int(cfg.num_threads))
    L.seed_everything(int(cfg.seed), workers=True, verbose=False)
    atomic_write_text(run_dir / "config.yaml", OmegaConf.to_yaml(cfg, resolve=True))

    paths = ensure_data(cfg)
    scene, dim, preset = str(cfg.scene.name), int(cfg.scene.dim), str(cfg.preset.data)
    verify_splits(paths, scene, dim, preset)
    stores = {s: TaskStore(p, scene=scene, dim=dim, preset=preset) for s, p in paths.items()}
    stats = compute_stats(stores["train"], log_params=_log_params(scene))
    spec = model_spec(cfg, stores["train"], stats)
    tr = cfg.trainer
    n_ctx_max = max(tr.test_context_sizes)
    eval_splits = [s for s in ("test", "test_ood") if s in stores]
    for s in ("val", *eval_splits):  # refuse impossible context sizes before training starts
        eval_episodes(stores[s], n_ctx_max, n_ctx_max, 1)

    model = _build_model(cfg, spec, stats)
    datasets = {
        s: EpisodeDataset(
            st,
            stats,
            float(cfg.scene.collider_radius),
            with_sdf="sdf" in model.aux,
            with_mesh_context=model.encoder.consumes == "mesh",
        )
        for s, st in stores.items()
    }
    train_loader, val_loader = _loaders(cfg, stores, datasets, n_ctx_max)
    method = effective_method(cfg)
    tags = {
        "method": method,
        "aux": str(cfg.aux.name),
        "seed": cfg.seed,
        "scene": scene,
        "preset": cfg.preset.name,
        "encoder": cfg.encoder.name,
        "simulator": cfg.simulator.name,
    }
    loggers = _loggers(cfg, run_dir, tags, plan.step if plan.action == "resume" else None)
    trainer, best_ckpt = _trainer(cfg, run_dir, loggers)
    if plan.action == "resume":
        log.info("resuming %s from %s (step %d)", run_dir, plan.checkpoint, plan.step)
        # set before fit: Lightning draws the first batch before any epoch hook runs
        train_loader.batch_sampler.start_at(plan.step)
    # deterministic=True also makes torch fill every new tensor with NaN, a guard for kernels
    # that read memory they never wrote; ours do not, and the fill costs 4-16 % of a CPU step
    # (benchmarks/baselines_smoke.py --deterministic [--nan-fill]).
    fill = torch.utils.deterministic.fill_uninitialized_memory
    torch.utils.deterministic.fill_uninitialized_memory = False
    try:
        t0 = time.perf_counter()
        trainer.fit(
            model,
            train_loader,
            val_loader,
            ckpt_path=str(plan.checkpoint) if plan.checkpoint else None,
        )
        wall = time.perf_counter() - t0
        clock = next((c for c in trainer.callbacks if isinstance(c, PeriodicCheckpoint)), None)
        total = wall if clock is None else clock.train_seconds()
        best = best_ckpt.best_model_path
        if best:
            model.load_state_dict(load_checkpoint(best, "best checkpoint")["state_dict"])
        model.to(trainer.strategy.root_device)
        results, speed, robust = _evaluate_run(cfg, model, datasets, eval_splits, n_ctx_max)
        # "test" is the contract's key; an OOD-only dataset reports its test_ood split there
        test = results[eval_splits[0]]
        metrics = {
            "scene": scene,
            "method": method,
            "encoder": str(cfg.encoder.name),
            "aggregator": str(cfg.aggregator.name),
            "simulator": str(cfg.simulator.name),
            "aux": tags["aux"],
            "seed": int(cfg.seed),
            "preset": str(cfg.preset.name),
            "run": run_dir.name,
            "n_params": model.n_params(),
            "train": {
                "steps": int(trainer.global_step),
                "wall_s": round(total, 2),  # every segment of a resumed run
                "segment_wall_s": round(wall, 2),
                "resumed_from_step": plan.step if plan.action == "resume" else None,
            },
            "test": test,
            "test_split": eval_splits[0],
            **{s: results[s] for s in eval_splits[1:]},
            "speed": speed,
            "stability": robust,
            "best_checkpoint": str(Path(best).relative_to(run_dir)) if best else None,
        }
        latents = task_latents(model, datasets[eval_splits[0]], n_ctx_max)
        if latents is not None:  # for the report's latent-space plot
            names = np.array(stores["train"].attrs["param_names"])
            np.savez(run_dir / "latents.npz", param_names=names, **latents)
        # one test rollout in world units for the report's qualitative panel
        sample = qualitative_sample(model, datasets[eval_splits[0]], n_ctx_max)
        np.savez(run_dir / "qualitative.npz", **sample)
        atomic_write_text(run_dir / "metrics.json", json.dumps(metrics, indent=2))
        for lg in loggers:
            lg.log_metrics(
                {f"test/rollout_mse_C{c}": v for c, v in test["rollout_mse"].items()}
                | {
                    f"test/encode_ms_C{n_ctx_max}": speed["encode_ms"][str(n_ctx_max)],
                    "test/rollout_ms": speed["rollout_ms"],
                },
                step=trainer.global_step,
            )
            lg.finalize("success")
    finally:
        torch.utils.deterministic.fill_uninitialized_memory = fill
        if cfg.logger.wandb:
            import wandb

            wandb.finish()
    return metrics
