"""``peach-train``: train and evaluate one model, or a sweep with ``-m`` (Hydra)."""

from __future__ import annotations

import json
import shutil
import sys
from pathlib import Path

import hydra
from hydra.core.config_store import ConfigStore
from omegaconf import DictConfig

import peach.cli._threads  # noqa: F401  (before numpy: a missing-data build runs the FEM here)
from peach.errors import PeachError
from peach.paths import conf_dir
from peach.registry import AGGREGATORS, ENCODERS, SIMULATORS


def register_plugin_configs() -> None:
    """Give every registered plugin without a YAML of its own a config node, so that
    ``encoder=<name>`` works for a third-party encoder that ships none (its constructor
    defaults then apply)."""
    cs = ConfigStore.instance()
    for group, reg in (
        ("encoder", ENCODERS),
        ("aggregator", AGGREGATORS),
        ("simulator", SIMULATORS),
    ):
        for name in reg.names():
            if not (conf_dir() / group / f"{name}.yaml").exists():
                cs.store(
                    group=group,
                    name=name,
                    node={"name": name, "hparams": {}},
                    provider="peach-plugins",
                )


def _discard_hydra_only_dir(run_dir: Path) -> None:
    """Remove ``run_dir`` when it holds nothing but what Hydra wrote before the settings were
    checked, so a refused command leaves no run directory behind."""
    if not run_dir.is_dir():
        return
    entries = list(run_dir.iterdir())
    if all(e.name == ".hydra" or (e.is_file() and e.suffix == ".log") for e in entries):
        shutil.rmtree(run_dir, ignore_errors=True)


@hydra.main(config_path=str(conf_dir()), config_name="train", version_base="1.3")
def _main(cfg: DictConfig) -> float | None:
    from hydra.core.hydra_config import HydraConfig

    from peach.training.module import NonFiniteLossError
    from peach.training.run import plan_run, train_and_evaluate
    from peach.training.trainer import (
        adopt_submitit_local_tasks,
        check_task_count,
        external_launcher,
        world_size,
    )

    run_dir = Path(HydraConfig.get().runtime.output_dir)
    multirun = HydraConfig.get().mode.name == "MULTIRUN"
    adopt_submitit_local_tasks()
    if multirun and world_size(cfg) > 1 and not external_launcher():
        print(
            "peach-train: error: a -m sweep with trainer.devices x trainer.num_nodes > 1 needs "
            "its processes started by torchrun or SLURM (docs/cluster.md): Lightning would "
            "start every process's sweep again",
            file=sys.stderr,
        )
        sys.exit(2)
    try:
        check_task_count(cfg)
        plan = plan_run(cfg, run_dir)
    except PeachError as exc:
        if multirun:  # the launcher goes on with the other jobs and reports this one
            run_dir.mkdir(parents=True, exist_ok=True)
            (run_dir / "error.txt").write_text(f"{type(exc).__name__}: {exc}\n")
            raise
        _discard_hydra_only_dir(run_dir)
        print(f"peach-train: error: {exc}", file=sys.stderr)
        sys.exit(2)
    if plan.action == "skip":
        done = run_dir / "metrics.json"
        print(
            f"peach-train: {done} exists with this configuration, skipping "
            "(skip_existing=false retrains)"
        )
        return json.loads(done.read_text())["test"]["rollout_mse"].get("8")
    try:
        metrics = train_and_evaluate(cfg, run_dir, plan)
    except Exception as exc:
        if multirun:  # the launcher goes on with the other jobs and reports this one
            (run_dir / "error.txt").write_text(f"{type(exc).__name__}: {exc}\n")
            raise
        if isinstance(exc, PeachError | NonFiniteLossError):
            print(f"peach-train: error: {exc}", file=sys.stderr)
            sys.exit(2)
        raise
    if not metrics:  # a data-parallel process other than the first
        return None
    mse = metrics["test"]["rollout_mse"]
    c = max(mse, key=int)
    print(f"peach-train: {run_dir}: test rollout MSE (C={c}) = {mse[c]:.4g}")
    return mse[c]


def main() -> None:
    register_plugin_configs()
    _main()


if __name__ == "__main__":
    main()
