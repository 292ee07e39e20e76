"""The Lightning trainer and its callbacks, from ``cfg.trainer``."""

from __future__ import annotations

import os
from datetime import timedelta
from pathlib import Path

from omegaconf import DictConfig

from peach.training.ema import ema_callback

# rank 0 tests the model after fit while the other processes of a sweep wait for the next run
DDP_TIMEOUT = timedelta(hours=4)


def world_size(cfg: DictConfig) -> int:
    """How many data-parallel processes the config asks for: devices per node x nodes."""
    return int(cfg.trainer.devices) * int(cfg.trainer.get("num_nodes", 1))


def adopt_submitit_local_tasks() -> None:
    """Inside a ``submitit_local`` job with several tasks, name each task's rank the way
    Lightning reads it (``LOCAL_RANK``, ``NODE_RANK``, a shared ``MASTER_PORT``), so the tasks
    join one data-parallel run as SLURM's tasks do through ``SLURM_PROCID``
    (``check_task_count`` then checks the count against the config)."""
    env = os.environ
    if "SUBMITIT_LOCAL_GLOBALID" not in env or "LOCAL_RANK" in env:
        return
    tasks = int(env.get("SUBMITIT_LOCAL_NTASKS", "1"))
    if tasks == 1:
        return
    env["LOCAL_RANK"] = env["SUBMITIT_LOCAL_LOCALID"]
    env["NODE_RANK"] = env.get("SUBMITIT_LOCAL_NODEID", "0")
    env["WORLD_SIZE"] = str(tasks * int(env.get("SUBMITIT_LOCAL_JOB_NUM_NODES", "1")))
    env.setdefault("MASTER_ADDR", "127.0.0.1")
    # every task of the job sees the same job id (the controller's pid), hence the same port
    env.setdefault("MASTER_PORT", str(20000 + int(env["SUBMITIT_LOCAL_JOB_ID"]) % 20000))


def check_task_count(cfg: DictConfig) -> None:
    """A submitit-local job's tasks must be the run's processes, one per device."""
    from peach.errors import ConfigError

    if "SUBMITIT_LOCAL_GLOBALID" not in os.environ:
        return
    tasks = int(os.environ.get("SUBMITIT_LOCAL_NTASKS", "1"))
    world = world_size(cfg)
    if tasks != world:
        raise ConfigError(
            f"hydra.launcher.tasks_per_node={tasks} but trainer.devices x trainer.num_nodes = "
            f"{world}: a job needs one task per data-parallel process"
        )


def external_launcher() -> bool:
    """Whether torchrun, SLURM or Lightning's own launcher started this process as one of
    several, so that Lightning must not start the others itself."""
    return any(k in os.environ for k in ("RANK", "LOCAL_RANK", "SLURM_PROCID"))


def global_rank(cfg: DictConfig) -> int:
    """This process's rank among the data-parallel processes, known before the trainer exists
    (from the launcher's environment); 0 for a single process."""
    env = os.environ
    for key in ("RANK", "SLURM_PROCID"):
        if key in env:
            return int(env[key])
    if "LOCAL_RANK" in env:  # Lightning's launcher: NODE_RANK x devices + LOCAL_RANK
        return int(env.get("NODE_RANK", 0)) * int(cfg.trainer.devices) + int(env["LOCAL_RANK"])
    return 0


def _strategy(cfg: DictConfig):
    name = str(cfg.trainer.get("strategy", "auto"))
    if name == "ddp" or (name == "auto" and world_size(cfg) > 1):
        from lightning.pytorch.strategies import DDPStrategy

        return DDPStrategy(timeout=DDP_TIMEOUT)  # gloo on CPU, NCCL on GPU
    return name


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
        num_nodes=int(tr.get("num_nodes", 1)),
        strategy=_strategy(cfg),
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
