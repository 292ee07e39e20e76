"""One training run from a resolved config: data, model, fit, test, ``metrics.json``."""

from __future__ import annotations

import json
import logging
import os
import time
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


def _loggers(cfg: DictConfig, run_dir: Path, tags: dict):
    from lightning.pytorch.loggers import CSVLogger

    loggers = []
    if cfg.logger.csv:
        loggers.append(CSVLogger(save_dir=str(run_dir), name="csv", version=""))
    if cfg.logger.wandb:
        mode = os.environ.get("WANDB_MODE", "offline")
        if mode not in ("online", "disabled"):
            os.environ["WANDB_MODE"] = mode = "offline"  # never touch the network unasked
        from lightning.pytorch.loggers import WandbLogger

        loggers.append(
            WandbLogger(
                project=str(cfg.logger.project),
                entity=cfg.logger.entity,
                save_dir=str(run_dir),
                offline=mode != "online",
                group=str(cfg.experiment_name),
                name=run_dir.name,
                tags=[f"{k}:{v}" for k, v in tags.items()],
                config=OmegaConf.to_container(cfg, resolve=True),
                job_type="train",
            )
        )
    return loggers


def train_and_evaluate(cfg: DictConfig, run_dir: str | Path) -> dict:
    import lightning as L
    from lightning.pytorch.callbacks import ModelCheckpoint, RichProgressBar

    run_dir = Path(run_dir)
    run_dir.mkdir(parents=True, exist_ok=True)
    torch.set_num_threads(int(cfg.num_threads))
    L.seed_everything(int(cfg.seed), workers=True, verbose=False)
    atomic_write_text(run_dir / "config.yaml", OmegaConf.to_yaml(cfg, resolve=True))

    paths = ensure_data(cfg)
    scene, dim = str(cfg.scene.name), int(cfg.scene.dim)
    stores = {s: TaskStore(p, scene=scene, dim=dim) for s, p in paths.items()}
    stats = compute_stats(stores["train"], log_params=_log_params(scene))
    spec = model_spec(cfg, stores["train"], stats)
    tr = cfg.trainer
    if not 1 <= int(tr.context_min) <= int(tr.context_max):
        raise ConfigError(
            f"trainer.context_min/max must satisfy 1 <= min <= max, got "
            f"{tr.context_min}/{tr.context_max}"
        )
    n_ctx_max = max(tr.test_context_sizes)
    eval_splits = [s for s in ("test", "test_ood") if s in stores]
    for s in ("val", *eval_splits):  # refuse impossible context sizes before training starts
        eval_episodes(stores[s], n_ctx_max, n_ctx_max, 1)

    model = PeachModule(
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
    consumes = model.encoder.consumes
    datasets = {
        s: EpisodeDataset(
            st,
            stats,
            float(cfg.scene.collider_radius),
            with_sdf="sdf" in model.aux,
            with_mesh_context=consumes == "mesh",
        )
        for s, st in stores.items()
    }
    train_loader = torch.utils.data.DataLoader(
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
    val_loader = torch.utils.data.DataLoader(
        datasets["val"],
        batch_sampler=[
            val_eps[k : k + int(tr.batch_size)] for k in range(0, len(val_eps), int(tr.batch_size))
        ],
        collate_fn=collate,
    )
    tags = {
        "method": str(cfg.method_name),
        "aux": str(cfg.aux.name),
        "seed": cfg.seed,
        "scene": scene,
        "preset": cfg.preset.name,
        "encoder": cfg.encoder.name,
        "simulator": cfg.simulator.name,
    }
    ckpt = ModelCheckpoint(
        dirpath=str(run_dir / "checkpoints"),
        filename="best",
        monitor="val/rollout_mse",
        mode="min",
        save_top_k=1,
        save_last=True,
    )
    callbacks = [ckpt]
    ema = ema_callback(tr.get("ema_decay"))
    if ema is not None:
        callbacks.append(ema)
    if tr.progress:
        callbacks.append(RichProgressBar())
    loggers = _loggers(cfg, run_dir, tags)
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
    )
    # deterministic=True also makes torch fill every new tensor with NaN, a guard for kernels
    # that read memory they never wrote; ours do not, and the fill costs 4-16 % of a CPU step
    # (benchmarks/baselines_smoke.py --deterministic [--nan-fill]).
    fill = torch.utils.deterministic.fill_uninitialized_memory
    torch.utils.deterministic.fill_uninitialized_memory = False
    try:
        t0 = time.perf_counter()
        trainer.fit(model, train_loader, val_loader, ckpt_path=cfg.ckpt_path)
        wall = time.perf_counter() - t0
        best = ckpt.best_model_path or ckpt.last_model_path
        if best:
            state = torch.load(best, map_location="cpu", weights_only=True)
            model.load_state_dict(state["state_dict"])
        model.to(trainer.strategy.root_device)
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
        # "test" is the contract's key; an OOD-only dataset reports its test_ood split there
        test = results[eval_splits[0]]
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
        metrics = {
            "scene": scene,
            "method": tags["method"],
            "encoder": str(cfg.encoder.name),
            "aggregator": str(cfg.aggregator.name),
            "simulator": str(cfg.simulator.name),
            "aux": tags["aux"],
            "seed": int(cfg.seed),
            "preset": str(cfg.preset.name),
            "n_params": model.n_params(),
            "train": {"steps": int(trainer.global_step), "wall_s": round(wall, 2)},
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
