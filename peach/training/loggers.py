"""The run's loggers: a CSV history that survives a resume and an offline-by-default wandb run."""

from __future__ import annotations

import os
from pathlib import Path

from omegaconf import DictConfig, OmegaConf

from peach.io import atomic_write_text


def _read_csv_history(path: Path, before_step: int) -> tuple[list[str], list[dict]]:
    """Header and rows of a CSV log written before ``before_step`` (what a resume keeps)."""
    import csv

    if not path.exists():
        return [], []
    with path.open(newline="") as f:
        reader = csv.DictReader(f)
        rows = [r for r in reader if r.get("step") and int(float(r["step"])) < before_step]
        return list(reader.fieldnames or []), rows


def build_loggers(
    cfg: DictConfig, run_dir: Path, tags: dict, resume_step: int | None = None
) -> list:
    """CSV and/or wandb loggers as ``cfg.logger`` asks; a resumed run (``resume_step``) keeps
    its CSV history before that step and continues its wandb run."""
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
