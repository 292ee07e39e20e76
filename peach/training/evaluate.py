"""Test evaluation: full-rollout MSE at every context size, per-step MSE, parameter MSE and
latency of the encoder (per context size) and of the rollout; for the report, the task latents
and one test rollout in world units (the qualitative panel)."""

from __future__ import annotations

import time
from collections.abc import Callable, Sequence
from dataclasses import replace

import numpy as np
import torch
from torchmetrics import MeanMetric

from peach.data.batch import ContextBatch
from peach.data.dataset import EpisodeDataset, collate, eval_episodes
from peach.interfaces import masked_rollout_mse
from peach.speed import synchronizer
from peach.training.module import PeachModule


def _batches(dataset: EpisodeDataset, episodes, batch_size: int, device=None):
    """(episodes, their collated batch) in chunks of ``batch_size``."""
    for k in range(0, len(episodes), batch_size):
        chunk = episodes[k : k + batch_size]
        batch = collate([dataset[e] for e in chunk])
        yield chunk, batch if device is None else batch.to(device)


@torch.no_grad()
def evaluate(
    model: PeachModule,
    dataset: EpisodeDataset,
    context_sizes: Sequence[int],
    batch_size: int = 4,
    max_targets: int | None = None,
    n_context_max: int = 8,
    progress: bool = False,
    surface: bool = False,
) -> dict:
    """Metrics on ``dataset`` (a test split): the ``test`` block of ``metrics.json``
    (docs/training.md, "metrics.json"); with ``surface``, also ``point_to_mesh`` (see
    :class:`SurfaceDistance`), from the largest context size's rollouts."""
    model.eval()
    rollout = {}
    per_step = None
    param_mse = MeanMetric(sync_on_compute=False)  # the first process tests alone
    has_param = "param" in model.aux and hasattr(model.aux["param"], "predict")
    sizes = list(context_sizes)
    if progress:
        from tqdm import tqdm

        sizes = tqdm(sizes, desc="test", unit="C")
    distance = SurfaceDistance(dataset) if surface else None
    device = next(model.parameters()).device
    for C in sizes:
        mse = MeanMetric(sync_on_compute=False)
        step_sum, step_n = None, 0
        episodes = eval_episodes(dataset.store, C, n_context_max, max_targets)
        for chunk, batch in _batches(dataset, episodes, batch_size, device):
            enc, latent = model.encode(batch)
            pred = model.simulator.rollout(batch.target, latent)
            B = batch.task_id.numel()
            mse.update(masked_rollout_mse(pred, batch.target), weight=B)
            if C == max(context_sizes):
                if distance is not None:
                    distance.update(chunk, pred)
                s = masked_rollout_mse(pred, batch.target, per_step=True) * B
                step_sum = s if step_sum is None else step_sum + s
                step_n += B
                if has_param and latent is not None:
                    p = model.aux["param"].predict(latent)
                    param_mse.update(((p - batch.params) ** 2).mean(), weight=B)
        rollout[str(C)] = float(mse.compute())
        if step_sum is not None:
            per_step = (step_sum / step_n).tolist()
    out = {
        "rollout_mse": rollout,
        "rollout_mse_per_step": per_step,
        "param_mse": float(param_mse.compute()) if param_mse.update_count else None,
    }
    if distance is not None:
        out["point_to_mesh"] = distance.compute()
    return out


class SurfaceDistance:
    """Mean distance from each test target's observed object points to the predicted surface
    (normalised units, as the rollout MSE), on ``n_frames`` observed frames spread over the
    trajectory (the last included). :meth:`compute` gives ``mean``, ``per_frame``
    [n_frames], the mesh ``frames`` they observe, and ``truth``, the same distance to the
    true surface (the floor set by the sensor: ~0 for ray-cast clouds).

    It is fed the rollouts the MSE was measured on, so it costs no extra simulation.
    """

    def __init__(self, dataset: EpisodeDataset, n_frames: int = 8) -> None:
        self.store, self.n_frames = dataset.store, n_frames
        stats = dataset.stats
        self.mean = np.asarray(stats.pos_mean, dtype=np.float64)
        self.scale = float(stats.pos_scale)
        self.d_pred: list[list[float]] = []  # per target: [n_frames]
        self.d_true: list[list[float]] = []
        self.frames = None

    def update(self, episodes: Sequence, pred: torch.Tensor) -> None:
        """``pred`` [B, T, N, D]: the normalised rollouts of ``episodes`` (B of them)."""
        from peach.sensing.point_to_mesh import object_surface, point_to_surface, spread_frames

        pred = pred.double().cpu().numpy()
        for b, ep in enumerate(episodes):
            rec = self.store.traj(ep.task, ep.target)
            pick = spread_frames(len(rec["pc_frames"]), self.n_frames)
            if self.frames is None:
                self.frames = rec["pc_frames"][pick]
            surface = object_surface(rec["cells"], rec["node_type"], rec["mesh_pos"].shape[-1])
            N = rec["mesh_pos"].shape[1]
            row_pred, row_true = [], []
            for j in pick:
                t = int(rec["pc_frames"][j])
                pts = rec["pc_pos"][j][rec["pc_type"][j] == 0]
                guess = pred[b, t, :N] * self.scale + self.mean
                row_pred.append(point_to_surface(pts, guess, surface).mean() / self.scale)
                row_true.append(
                    point_to_surface(pts, rec["mesh_pos"][t], surface).mean() / self.scale
                )
            self.d_pred.append(row_pred)
            self.d_true.append(row_true)

    def compute(self) -> dict:
        if not self.d_pred:
            raise ValueError("SurfaceDistance.compute: no rollouts were given to update()")
        per_frame = np.mean(self.d_pred, axis=0)
        return {
            "mean": float(per_frame.mean()),
            "per_frame": per_frame.tolist(),
            "frames": [int(f) for f in self.frames],
            "truth": float(np.mean(self.d_true)),
        }


@torch.no_grad()
def measure_speed(
    model: PeachModule, dataset: EpisodeDataset, context_sizes: Sequence[int], repeats: int = 5
) -> dict:
    """Median wall time (ms) to encode C contexts of one task, and to roll out one target."""
    model.eval()
    device = next(model.parameters()).device

    sync = synchronizer(device)

    def median_ms(fn) -> float:
        fn()  # warm-up
        sync()
        ts = []
        for _ in range(repeats):
            t0 = time.perf_counter()
            fn()
            sync()
            ts.append(time.perf_counter() - t0)
        return 1e3 * sorted(ts)[len(ts) // 2]

    encode = {}
    for C in context_sizes:
        batch = collate([dataset[eval_episodes(dataset.store, C, max(context_sizes), 1)[0]]]).to(
            device
        )
        encode[str(C)] = round(median_ms(lambda b=batch: model.encode(b)), 3)
    batch = collate(
        [dataset[eval_episodes(dataset.store, max(context_sizes), max(context_sizes), 1)[0]]]
    ).to(device)
    _, latent = model.encode(batch)
    roll = median_ms(lambda: model.simulator.rollout(batch.target, latent))
    return {"encode_ms": encode, "rollout_ms": round(roll, 3), "device": device.type}


def _noise(sigma: float, gen: torch.Generator) -> Callable[[ContextBatch], ContextBatch]:
    def f(ctx: ContextBatch) -> ContextBatch:
        eps = torch.randn(ctx.pc_pos.shape, generator=gen).to(ctx.pc_pos)
        return replace(ctx, pc_pos=ctx.pc_pos + sigma * eps)

    return f


def _dropout(frac: float, gen: torch.Generator) -> Callable[[ContextBatch], ContextBatch]:
    """Drop ``frac`` of each frame's points, refilled with copies of surviving points."""

    def f(ctx: ContextBatch) -> ContextBatch:
        *lead, P, D = ctx.pc_pos.shape
        pos, typ = ctx.pc_pos.reshape(-1, P, D), ctx.pc_type.reshape(-1, P)
        keep = max(1, round(P * (1 - frac)))
        order = torch.rand(pos.shape[:2], generator=gen).argsort(1)
        src = order[:, :keep].gather(1, torch.randint(keep, (pos.shape[0], P), generator=gen))
        src[:, :keep] = order[:, :keep]
        pos = pos.gather(1, src[..., None].expand(-1, -1, D).to(pos.device))
        typ = typ.gather(1, src.to(typ.device))
        return replace(ctx, pc_pos=pos.reshape(*lead, P, D), pc_type=typ.reshape(*lead, P))

    return f


@torch.no_grad()
def stability(
    model: PeachModule,
    dataset: EpisodeDataset,
    n_context: int,
    noise_levels: Sequence[float] = (0.0, 0.005, 0.01, 0.02, 0.05),
    dropout_fractions: Sequence[float] = (0.0, 0.25, 0.5, 0.75),
    batch_size: int = 4,
    max_targets: int | None = None,
    diverge_factor: float = 10.0,
    seed: int = 0,
) -> dict:
    """Test rollouts at C = ``n_context`` under test-time point-cloud noise (std, normalised
    units) and point dropout, and the fraction of rollouts that diverge: non-finite, or an
    MSE above ``diverge_factor`` times that of staying at the initial state."""
    model.eval()
    episodes = eval_episodes(dataset.store, n_context, n_context, max_targets)
    gen = torch.Generator().manual_seed(seed)

    def run(perturb=None) -> tuple[float, float]:
        errs, diverged = [], []
        for _, batch in _batches(dataset, episodes, batch_size):
            if perturb is not None:
                batch = replace(batch, context=perturb(batch.context))
            pred = model(batch)
            err = masked_rollout_mse(pred, batch.target, per_sample=True)
            still = batch.target.mesh_pos[:, :1].expand_as(pred)
            base = masked_rollout_mse(still, batch.target, per_sample=True)
            diverged.append(~torch.isfinite(err) | (err > diverge_factor * base))
            errs.append(err)
        err, div = torch.cat(errs), torch.cat(diverged)
        ok = err[torch.isfinite(err)]
        return (float(ok.mean()) if ok.numel() else float("nan")), float(div.float().mean())

    clean_mse, clean_div = run()
    out = {
        "context_size": n_context,
        "diverge_factor": diverge_factor,
        "diverged_fraction": clean_div,
        "noise": {},
        "dropout": {},
    }
    uses_points = model.encoder.consumes == "points"
    for s in noise_levels:
        out["noise"][str(s)] = run(_noise(s, gen))[0] if uses_points and s > 0 else clean_mse
    for f in dropout_fractions:
        out["dropout"][str(f)] = run(_dropout(f, gen))[0] if uses_points and f > 0 else clean_mse
    return out


@torch.no_grad()
def task_latents(model: PeachModule, dataset: EpisodeDataset, n_context: int) -> dict | None:
    """Aggregated latent of every task from its first ``n_context`` trajectories, with the
    task's raw parameters: {"latents" [tasks, d], "params" [tasks, A]}; None without latents."""
    model.eval()
    if not model.encoder.provides_latent:
        return None
    lat, par = [], []
    for i in range(dataset.store.n_tasks):
        batch = collate([dataset[eval_episodes(dataset.store, n_context, n_context, 1)[i]]])
        lat.append(model.encode(batch)[1][0].cpu())
        par.append(torch.as_tensor(dataset.store.params(i)))
    return {"latents": torch.stack(lat).numpy(), "params": torch.stack(par).numpy()}


@torch.no_grad()
def qualitative_sample(model: PeachModule, dataset: EpisodeDataset, n_context: int) -> dict:
    """One test rollout for the report's qualitative panel, in world units (plain arrays).

    The first evaluation episode at C = ``n_context`` (task 0, its first target): ``truth``
    and ``pred`` [T, N, D], ``cells`` [F, 3], ``node_type`` [N], the first context
    trajectory's clouds ``context_pc`` [1, K, P, D] and ``context_pc_type`` [1, K, P] (data:
    saved whatever the encoder reads; the panel draws one, so the other C - 1 are not
    stored), ``context_frames`` [K] (the mesh frames they observe), ``n_context`` (C),
    ``task``, ``target``, the position normalisation ``pos_mean`` [D] and
    ``pos_scale`` (to compare errors with metrics.json) and ``consumes`` (what the encoder
    reads: "points", "mesh", "params" or "none").
    """
    model.eval()
    store, stats = dataset.store, dataset.stats
    ep = eval_episodes(store, n_context, n_context, 1)[0]
    device = next(model.parameters()).device
    batch = collate([dataset[ep]]).to(device)
    _, latent = model.encode(batch)
    pred = model.simulator.rollout(batch.target, latent)[0].double().cpu().numpy()
    mean, scale = np.asarray(stats.pos_mean, dtype=np.float64), float(stats.pos_scale)
    rec = store.traj(ep.task, ep.target)
    first = store.traj(ep.task, ep.context[0])
    return {
        "truth": np.asarray(rec["mesh_pos"], dtype=np.float32),
        "pred": (pred * scale + mean).astype(np.float32),
        "cells": np.asarray(rec["cells"], dtype=np.int64),
        "node_type": np.asarray(rec["node_type"], dtype=np.int64),
        "context_pc": np.asarray(first["pc_pos"], dtype=np.float32)[None],
        "context_pc_type": np.asarray(first["pc_type"], dtype=np.int64)[None],
        "context_frames": np.asarray(first["pc_frames"], dtype=np.int64),
        "n_context": np.int64(len(ep.context)),
        "task": np.int64(ep.task),
        "target": np.int64(ep.target),
        "pos_mean": mean,
        "pos_scale": np.float64(scale),
        "consumes": np.array(str(model.encoder.consumes)),
    }
