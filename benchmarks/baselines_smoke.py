"""Parameter count and training-step time of every method at one preset, on real data.

    python benchmarks/baselines_smoke.py [--scene deforming_block] [--preset small]
        [--data-dir data] [--steps 10] [--threads 1] [--out docs/results/baselines_smoke.md]
        [--methods peach ...] [--deterministic [--nan-fill]]

Each step is one optimiser step (forward, backward, AdamW) on a batch drawn by the training
sampler (C ~ U{1..8}); the median over ``--steps`` steps after two warm-up steps is reported.
``--deterministic`` runs torch's deterministic algorithms as ``peach-train`` does (without the
NaN fill of new tensors); ``--nan-fill`` adds that fill, torch's default in that mode.
"""

from __future__ import annotations

import argparse
import statistics
import time
from dataclasses import replace
from pathlib import Path

import torch
from hydra import compose, initialize_config_dir

from peach.data.dataset import EpisodeDataset, EpisodeSampler, TaskStore, collate
from peach.data.format import split_path
from peach.data.normalize import compute_stats
from peach.methods import methods
from peach.paths import conf_dir
from peach.training.datamodule import model_spec
from peach.training.module import PeachModule
from peach.training.run import model_config

# every method, in the reports' column order (conf/method/*.yaml)
METHODS = tuple(
    sorted(methods(), key=lambda m: (methods()[m].order is None, methods()[m].order or 0, m))
)


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--scene", default="deforming_block")
    ap.add_argument("--preset", default="small")
    ap.add_argument("--data-dir", default="data")
    ap.add_argument("--steps", type=int, default=10)
    ap.add_argument("--threads", type=int, default=1)
    ap.add_argument("--methods", nargs="*", default=list(METHODS))
    ap.add_argument("--out", default="docs/results/baselines_smoke.md")
    ap.add_argument("--deterministic", action="store_true")
    ap.add_argument("--nan-fill", action="store_true")
    a = ap.parse_args()
    torch.set_num_threads(a.threads)
    torch.use_deterministic_algorithms(a.deterministic)
    torch.utils.deterministic.fill_uninitialized_memory = a.nan_fill
    rows = []
    store = stats = None
    for method in a.methods:
        with initialize_config_dir(str(conf_dir()), version_base="1.3"):
            cfg = compose(
                "train",
                overrides=[
                    f"scene={a.scene}",
                    f"preset={a.preset}",
                    f"method={method}",
                    f"data_dir={a.data_dir}",
                ],
            )
        if store is None:
            store = TaskStore(split_path(a.data_dir, a.scene, cfg.preset.data, "train"))
            stats = compute_stats(store)
        spec = model_spec(cfg, store, stats)
        torch.manual_seed(0)
        model = PeachModule(
            model_config(cfg),
            spec.__dict__,
            stats.to_dict(),
            {"lr": 1e-3, "weight_decay": 1e-4, "max_steps": 100},
            augment=dict(cfg.augment),
        )
        ds = EpisodeDataset(
            store,
            stats,
            float(cfg.scene.collider_radius),
            with_sdf="sdf" in model.aux,
            with_mesh_context=model.encoder.consumes == "mesh",
        )
        sampler = iter(
            EpisodeSampler(store, int(cfg.trainer.batch_size), 1, int(cfg.trainer.context_max), 0)
        )
        opt = torch.optim.AdamW(model.parameters(), 1e-3)
        times = []
        for k in range(a.steps + 2):
            batch = collate([ds[e] for e in next(sampler)])
            t0 = time.perf_counter()
            if model.augment.enabled:
                batch = replace(batch, context=model.augment(batch.context))
            loss = model.losses(batch)["total"]
            opt.zero_grad()
            loss.backward()
            opt.step()
            if k >= 2:
                times.append(time.perf_counter() - t0)
        n = model.n_params()
        rows.append(
            (
                method,
                cfg.encoder.name,
                cfg.simulator.name,
                n,
                statistics.median(times),
                int(cfg.trainer.batch_size),
            )
        )
        print(f"{method}: {n['total']} params, {1e3 * rows[-1][4]:.0f} ms/step", flush=True)
    lines = [
        f"# Baselines: size and training-step time ({a.scene}, preset `{a.preset}`)",
        "",
        f"Command: `python benchmarks/baselines_smoke.py --scene {a.scene} --preset {a.preset} "
        f"--threads {a.threads}` on this project's CPU machine (2 cores, no GPU), "
        f"{a.threads} torch thread(s); median of {a.steps} optimiser steps after 2 warm-up "
        f"steps, batch of {rows[0][5]} tasks, context size C ~ U{{1..8}} per batch.",
        "",
        "| method | encoder | simulator | params encoder | simulator | aux | total | ms / step |",
        "|---|---|---|---|---|---|---|---|",
    ]
    for method, enc, sim, n, t, _ in rows:
        lines.append(
            f"| {method} | {enc} | {sim} | {n['encoder']:,} | {n['simulator']:,} | "
            f"{n['aux']:,} | {n['total']:,} | {1e3 * t:.0f} |"
        )
    Path(a.out).write_text("\n".join(lines) + "\n")
    print(f"wrote {a.out}")


if __name__ == "__main__":
    main()
