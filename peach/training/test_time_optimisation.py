"""Test-time optimisation (TTO): the baseline that fits the material instead of encoding it.

A trained simulator is kept fixed; for a test task, one latent is fitted by gradient descent
so that the simulated context trajectories match their observed point clouds (a one-sided
Chamfer loss: each observed object point to the nearest point sampled on the simulated
object surface). The fitted latent then rolls out the task's targets, exactly as an encoded
one would. This is what PEACH's encoder replaces with one forward pass; its accuracy and
wall time are what the encoder is charted against (the paper's project page: ~82 s of
optimisation against ~0.6 s of inference).
"""

from __future__ import annotations

import time

import numpy as np
import torch
from torch import Tensor

from peach.data.dataset import Episode, EpisodeDataset, collate, eval_episodes
from peach.interfaces import masked_rollout_mse
from peach.sensing.point_to_mesh import object_surface, spread_frames


def surface_samples(cells: np.ndarray, node_type: np.ndarray, n_nodes: int, dim: int) -> Tensor:
    """Weights ``[S, N]`` that map node positions to points on the object's surface: its
    nodes, plus the midpoint and quarter points of each outline edge (2D) or the centroid of
    each triangle (3D), so a ray-cast cloud of a correct shape has ~0 loss."""
    surface = object_surface(cells, node_type, dim)
    own = np.unique(surface)
    rows = [np.eye(n_nodes)[own]]
    k = surface.shape[1]
    fracs = (0.25, 0.5, 0.75) if k == 2 else (None,)
    for f in fracs:
        w = np.zeros((len(surface), n_nodes))
        share = (1 - f, f) if f is not None else (1 / 3,) * 3
        for j in range(k):
            np.add.at(w, (np.arange(len(surface)), surface[:, j]), share[j])
        rows.append(w)
    return torch.from_numpy(np.concatenate(rows)).float()


def chamfer_to_surface(points: Tensor, valid: Tensor, nodes: Tensor, weights: Tensor) -> Tensor:
    """Mean squared distance from each valid observed point to the nearest surface sample.

    ``points [K, P, D]`` observed clouds, ``valid [K, P]`` object points, ``nodes [K, N, D]``
    simulated node positions at the observed frames, ``weights [S, N]``."""
    samples = torch.einsum("sn,knd->ksd", weights, nodes)  # [K, S, D]
    d2 = torch.cdist(points, samples).square().min(-1).values  # [K, P]
    return (d2 * valid).sum() / valid.sum().clamp_min(1)


class ContextFit:
    """The context trajectories of one task, ready to be simulated under a trial latent and
    compared with what was observed of them (normalised units)."""

    def __init__(self, dataset: EpisodeDataset, task: int, context: tuple[int, ...], frames: int):
        store, stats = dataset.store, dataset.stats
        self.batch = collate([dataset[Episode(task, (j,), j)] for j in context])
        self.clouds, self.valid, self.frames, self.weights = [], [], [], []
        for j in context:
            rec = store.traj(task, j)
            pick = spread_frames(len(rec["pc_frames"]), frames)
            self.frames.append(torch.from_numpy(rec["pc_frames"][pick].astype(np.int64)))
            self.clouds.append(torch.from_numpy(stats.pos(rec["pc_pos"][pick])))
            self.valid.append(torch.from_numpy(rec["pc_type"][pick] == 0).float())
            N, dim = rec["mesh_pos"].shape[1:]
            self.weights.append(surface_samples(rec["cells"], rec["node_type"], N, dim))

    def loss(self, simulator, latent: Tensor) -> Tensor:
        """Chamfer loss of the context rollouts under ``latent [1, L]`` (or None)."""
        B = len(self.clouds)
        pred = simulator.rollout(
            self.batch.target, None if latent is None else latent.expand(B, -1)
        )
        total = 0.0
        for b in range(B):
            N = self.weights[b].shape[1]
            nodes = pred[b, self.frames[b], :N]
            total = total + chamfer_to_surface(
                self.clouds[b], self.valid[b], nodes, self.weights[b]
            )
        return total / B


def fit_latent(
    model,
    fit: ContextFit,
    init: Tensor,
    iters: int = 50,
    lr: float = 0.05,
) -> tuple[Tensor, list[float]]:
    """Adam on the latent ``init [1, L]`` for ``iters`` steps with the simulator frozen;
    returns the latent with the lowest loss seen and the loss curve."""
    sim = model.simulator
    was = [p.requires_grad for p in sim.parameters()]
    for p in sim.parameters():
        p.requires_grad_(False)
    z = init.detach().clone().requires_grad_(True)
    opt = torch.optim.Adam([z], lr=lr)
    best, best_loss, curve = z.detach().clone(), float("inf"), []
    try:
        for _ in range(iters):
            opt.zero_grad()
            loss = fit.loss(sim, z)
            loss.backward()
            curve.append(float(loss.detach()))
            if curve[-1] < best_loss:
                best, best_loss = z.detach().clone(), curve[-1]
            opt.step()
    finally:
        for p, r in zip(sim.parameters(), was, strict=True):
            p.requires_grad_(r)
    with torch.no_grad():
        final = float(fit.loss(sim, z.detach()))
    if final < best_loss:
        best = z.detach().clone()
    return best, curve


def evaluate_tto(
    model,
    dataset: EpisodeDataset,
    n_context: int = 8,
    iters: int = 50,
    lr: float = 0.05,
    init: str = "zeros",
    frames: int = 8,
    max_targets: int | None = None,
    max_tasks: int | None = None,
    progress: bool = False,
) -> dict:
    """Fit one latent per test task from its first ``n_context`` trajectories and roll out
    its targets (those ``eval_episodes`` tests): full-rollout MSE, the fit's wall time per
    task, and the Chamfer loss before and after. ``init``: ``zeros`` or ``encoder`` (start
    from the model's own encoding of the same contexts: TTO as a refinement)."""
    if model.simulator.latent_dim == 0:
        raise ValueError("test-time optimisation needs a simulator conditioned on a latent; "
                         "this model's has none (No Context)")  # fmt: skip
    if init not in ("zeros", "encoder"):
        raise ValueError(f"init must be 'zeros' or 'encoder', got {init!r}")
    model.eval()
    episodes = eval_episodes(dataset.store, n_context, n_context, max_targets)
    tasks = sorted({e.task for e in episodes})[:max_tasks]
    if progress:
        from tqdm import tqdm

        tasks = tqdm(tasks, desc="tto", unit="task")
    mse_sum, n, seconds, before, after, param_err = 0.0, 0, [], [], [], []
    for task in tasks:
        eps = [e for e in episodes if e.task == task]
        fit = ContextFit(dataset, task, eps[0].context, frames)
        batch = collate([dataset[e] for e in eps])
        with torch.no_grad():
            if init == "encoder":  # the task's targets share one context: encode it once
                _, z0 = model.encode(collate([dataset[eps[0]]]))
            else:
                z0 = torch.zeros(1, model.simulator.latent_dim)
            before.append(float(fit.loss(model.simulator, z0)))
        t0 = time.perf_counter()
        z, curve = fit_latent(model, fit, z0, iters=iters, lr=lr)
        seconds.append(time.perf_counter() - t0)
        with torch.no_grad():
            after.append(float(fit.loss(model.simulator, z)))
            pred = model.simulator.rollout(batch.target, z.expand(len(eps), -1))
            mse_sum += float(masked_rollout_mse(pred, batch.target)) * len(eps)
            n += len(eps)
            if z.shape[1] == batch.params.shape[1]:  # an Oracle's latent is the parameters
                param_err.append(float(((z[0] - batch.params[0]) ** 2).mean()))
    return {
        "rollout_mse": mse_sum / n,
        "fit_seconds_per_task": float(np.median(seconds)),
        "chamfer_before": float(np.mean(before)),
        "chamfer_after": float(np.mean(after)),
        "param_mse": float(np.mean(param_err)) if param_err else None,
        "tasks": len(seconds),
        "targets": n,
        "iters": iters,
        "lr": lr,
        "init": init,
        "n_context": n_context,
    }
