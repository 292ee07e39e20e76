"""Test evaluation: full-rollout MSE at every context size, per-step MSE, parameter MSE and
latency of the encoder (per context size) and of the rollout."""

from __future__ import annotations

import time
from collections.abc import Sequence

import torch
from torchmetrics import MeanMetric

from peach.data.dataset import EpisodeDataset, collate, eval_episodes
from peach.interfaces import masked_rollout_mse
from peach.training.module import PeachModule


def _batches(dataset: EpisodeDataset, episodes, batch_size: int):
    for k in range(0, len(episodes), batch_size):
        yield collate([dataset[e] for e in episodes[k : k + batch_size]])


@torch.no_grad()
def evaluate(
    model: PeachModule,
    dataset: EpisodeDataset,
    context_sizes: Sequence[int],
    batch_size: int = 4,
    max_targets: int | None = None,
    n_context_max: int = 8,
    progress: bool = False,
) -> dict:
    """Metrics on ``dataset`` (a test split); see DESIGN.md's ``metrics.json``."""
    model.eval()
    rollout = {}
    per_step = None
    param_mse = MeanMetric()
    has_param = "param" in model.aux and hasattr(model.aux["param"], "predict")
    sizes = list(context_sizes)
    if progress:
        from tqdm import tqdm

        sizes = tqdm(sizes, desc="test", unit="C")
    for C in sizes:
        mse = MeanMetric()
        step_sum, step_n = None, 0
        for batch in _batches(
            dataset, eval_episodes(dataset.store, C, n_context_max, max_targets), batch_size
        ):
            enc, latent = model.encode(batch)
            pred = model.simulator.rollout(batch.target, latent)
            B = batch.task_id.numel()
            mse.update(masked_rollout_mse(pred, batch.target), weight=B)
            if C == max(context_sizes):
                s = masked_rollout_mse(pred, batch.target, per_step=True) * B
                step_sum = s if step_sum is None else step_sum + s
                step_n += B
                if has_param and latent is not None:
                    p = model.aux["param"].predict(latent)
                    param_mse.update(((p - batch.params) ** 2).mean(), weight=B)
        rollout[str(C)] = float(mse.compute())
        if step_sum is not None:
            per_step = (step_sum / step_n).tolist()
    return {
        "rollout_mse": rollout,
        "rollout_mse_per_step": per_step,
        "param_mse": float(param_mse.compute()) if param_mse.update_count else None,
    }


@torch.no_grad()
def measure_speed(
    model: PeachModule, dataset: EpisodeDataset, context_sizes: Sequence[int], repeats: int = 5
) -> dict:
    """Median wall time (ms) to encode C contexts of one task, and to roll out one target."""
    model.eval()
    device = next(model.parameters()).device

    def median_ms(fn) -> float:
        fn()  # warm-up
        ts = []
        for _ in range(repeats):
            t0 = time.perf_counter()
            fn()
            if device.type == "cuda":
                torch.cuda.synchronize()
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
