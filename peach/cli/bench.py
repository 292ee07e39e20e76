"""``peach-bench --scene deforming_block --size small --method peach [--checkpoint CKPT]
[--threads 1 2] [--repeats 7] [--device cuda] [--json FILE]``: speed of a model on a scene's
real shapes.

No dataset is needed: one trajectory of the scene's own FEM (timed, for the FEM column)
gives every shape, and the model is built from the training config at ``--size`` with random
weights (speed does not depend on the weights) or loaded from ``--checkpoint``.
"""

from __future__ import annotations

import argparse
import json
import os
import platform
import sys
from datetime import date
from pathlib import Path
from typing import TYPE_CHECKING

import peach.cli._threads  # noqa: F401  (BLAS at one thread, as peach-data runs the FEM)
from peach.environment import environment
from peach.errors import PeachError
from peach.io import atomic_write_text

if TYPE_CHECKING:
    import torch

PROG = "peach-bench"


def _parser() -> argparse.ArgumentParser:
    p = argparse.ArgumentParser(prog=PROG, description=__doc__.split("\n\n")[1].replace("\n", " "))
    p.add_argument("--scene", default="deforming_block")
    p.add_argument(
        "--size", default="small", help="preset whose sizes build the model (tiny|small|paper)"
    )
    p.add_argument("--method", default="peach")
    p.add_argument("--checkpoint", default=None, help="time a trained model instead")
    p.add_argument("--threads", type=int, nargs="+", default=[1, 2])
    p.add_argument("--repeats", type=int, default=7)
    p.add_argument(
        "--batches", type=int, nargs="+", default=[1, 16, 64], help="rollout batch sizes"
    )
    p.add_argument("--fem-trajectories", type=int, default=3)
    p.add_argument(
        "--compile",
        action="store_true",
        help="time the rollouts through torch.compile (the warm-up round compiles)",
    )
    p.add_argument(
        "--heap",
        choices=("reuse", "system"),
        default="reuse",
        help="reuse: large tensors from the reused heap, as peach-simulate runs "
        "(peach.heap); system: malloc as it is",
    )
    p.add_argument(
        "--no-train-step",
        action="store_true",
        help="skip the training step (e.g. a paper-size graph whose backward pass does not fit "
        "in memory); train_step_ms is then null and peak_rss_mb is inference only",
    )
    p.add_argument(
        "--device",
        default="cpu",
        help="torch device the model is timed on (cpu, cuda, cuda:1); the FEM runs on the CPU",
    )
    p.add_argument("--json", default=None, metavar="FILE", help="write the figures to FILE")
    p.add_argument("overrides", nargs="*", help="peach-train config overrides (key=value)")
    return p


def check_device(name: str) -> torch.device:
    """``name`` as a torch device that this torch can time on; PeachError naming it if not."""
    import torch

    try:
        device = torch.device(name)
    except (RuntimeError, ValueError) as exc:
        raise PeachError(f"--device {name!r} is not a torch device ({exc})") from exc
    if device.type not in ("cpu", "cuda"):
        raise PeachError(f"--device {name!r}: expected cpu or cuda[:index]")
    if device.type == "cuda":
        if not torch.cuda.is_available():
            raise PeachError(
                f"--device {name!r}: this torch ({torch.__version__}) sees no CUDA device"
            )
        if device.index is not None and device.index >= torch.cuda.device_count():
            raise PeachError(
                f"--device {name!r}: only {torch.cuda.device_count()} CUDA device(s) visible"
            )
    return device


def build(args, workload=None) -> tuple:
    """The module, its workload (``workload`` when given: one generated trajectory serves
    every method of a scene), the preset's sizes and the training batch size."""
    import torch
    from hydra import compose, initialize_config_dir
    from omegaconf import OmegaConf

    from peach.paths import conf_dir
    from peach.speed import scene_workload
    from peach.training.module import PeachModule
    from peach.training.run import model_config

    if args.repeats < 1 or min(args.threads) < 1 or min(args.batches) < 1:
        raise PeachError("--repeats, --threads and --batches must be >= 1")
    check_device(args.device)
    with initialize_config_dir(str(conf_dir()), version_base="1.3"):
        cfg = compose(
            "train",
            overrides=[
                f"scene={args.scene}",
                f"preset={args.size}",
                f"method={args.method}",
                *args.overrides,
            ],
        )
    torch.manual_seed(0)
    if args.checkpoint:
        import peach

        module = peach.load(args.checkpoint).module
        w = scene_workload(args.scene, args.size, module.spec.latent_dim, args.fem_trajectories)
    else:
        w = workload or scene_workload(
            args.scene, args.size, int(cfg.sizes.latent_dim), args.fem_trajectories
        )
        module = PeachModule(
            model_cfg=model_config(cfg),
            spec=w.spec.__dict__,
            stats=w.stats.to_dict(),
            optim={"lr": 1e-4, "weight_decay": 0.0, "max_steps": 1},
            augment={"enabled": False},
        )
    return module, w, OmegaConf.to_container(cfg.sizes, resolve=True), int(cfg.trainer.batch_size)


def _device_name(name: str) -> str:
    import torch

    device = torch.device(name)
    return torch.cuda.get_device_name(device) if device.type == "cuda" else "cpu"


def main(argv: list[str] | None = None) -> int:
    args = _parser().parse_args(argv)
    import numpy as np
    import torch

    from peach.heap import reuse_freed_memory
    from peach.speed import measure

    heap = "reuse" if args.heap == "reuse" and reuse_freed_memory() else "system"
    try:
        module, w, sizes, batch_size = build(args)
    except PeachError as exc:
        print(f"{PROG}: error: {exc}", file=sys.stderr)
        return 2
    result = {
        "scene": args.scene,
        "size": args.size,
        "method": args.method,
        "checkpoint": args.checkpoint,
        "overrides": args.overrides,
        "sizes": sizes,
        "heap": heap,
        "n_params": module.n_params(),
        "shapes": {
            "frames": w.spec.n_frames,
            "nodes": int(w.record["mesh_pos"].shape[1]),
            "observed_frames": w.spec.n_observed,
            "points": w.spec.n_points,
        },
        "fem_ms_per_trajectory": round(float(np.median(w.fem_s)) * 1e3, 1),
        "machine": {
            "cpu_count": os.cpu_count(),
            "platform": platform.platform(),
            "torch": torch.__version__,
            "device": _device_name(args.device),
        },
        # The full record peach-data and peach-train keep: CPU model and package versions.
        "environment": environment(),
        "date": date.today().isoformat(),
        "by_threads": {},
    }
    for t in args.threads:
        torch.set_num_threads(t)
        result["by_threads"][str(t)] = measure(
            module,
            w,
            args.repeats,
            batches=args.batches,
            train_batch=batch_size,
            compile_rollout=args.compile,
            train_step=not args.no_train_step,
            device=args.device,
        )
    first = result["by_threads"][str(args.threads[0])]
    result |= {"threads": args.threads[0], **first}
    text = json.dumps(result, indent=2)
    if args.json:
        path = Path(args.json)
        path.parent.mkdir(parents=True, exist_ok=True)
        atomic_write_text(path, text)
    print(text)
    return 0


if __name__ == "__main__":
    sys.exit(main())
