"""The Lightning trainer and its callbacks, from ``cfg.trainer``."""

from __future__ import annotations

from pathlib import Path

from omegaconf import DictConfig

from peach.training.ema import ema_callback


def build_trainer(cfg: DictConfig, run_dir: Path, loggers: list):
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
