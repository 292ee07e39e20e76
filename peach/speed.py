"""Speed of a model at a scene's real shapes, with no dataset: encode, rollout, FEM, training.

One trajectory is generated with the scene's own FEM (timed: the FEM cost per trajectory)
and gives every shape; the model is built from the training config at the chosen size with
random weights (or loaded from a checkpoint).  Repeats of all measurements alternate, so a
slow spell of a shared machine spreads over all of them instead of biasing one; each figure
is the median with its spread (min, max).
"""

from __future__ import annotations

import resource
import time
from collections.abc import Callable, Sequence
from dataclasses import dataclass

import numpy as np
import torch

from peach.data.dataset import collate, context_sample, target_sample
from peach.data.normalize import Stats, nearest_neighbour_spacing
from peach.interfaces import ModelSpec

BATCHES = (1, 16, 64)
CONTEXTS = tuple(range(1, 9))
MATMUL = (50000, 144, 48)  # [M, K] x [K, N]: the shape of an edge MLP's first layer


@dataclass
class Workload:
    """What one model at one size is timed on."""

    spec: ModelSpec
    stats: Stats
    record: dict  # one generated trajectory (world units)
    fem_s: list[float]  # seconds of each FEM trajectory generated


def scene_workload(
    scene_name: str, preset: str, latent_dim: int, n_fem: int = 3, seed: int = 0
) -> Workload:
    """Generate ``n_fem`` trajectories of ``scene_name`` at ``preset`` (timed, after one
    untimed warm-up trajectory) and derive the model's shapes and normalisation from them."""
    from peach.registry import SCENES

    scene = SCENES.get(scene_name)()
    pre = scene.preset(preset)
    rng = np.random.default_rng(seed)
    params = scene.sample_params(rng, "train", pre)
    fem_s, record = [], None
    for k in range(n_fem + 1):  # the first one warms up (imports, caches) and is not timed
        t0 = time.perf_counter()
        record = scene.generate_trajectory(params, np.random.default_rng([seed, k]), pre)
        if k:
            fem_s.append(time.perf_counter() - t0)
    x = record["mesh_pos"].astype(np.float64).reshape(-1, scene.dim)
    lo = [scene.param_ranges[n][0] for n in scene.param_names]
    hi = [scene.param_ranges[n][1] for n in scene.param_names]
    load = record.get("node_load")
    pos_scale = float(np.sqrt(x.var(0).mean()))
    spacing = nearest_neighbour_spacing(list(record["pc_pos"].astype(np.float64)))
    stats = Stats(
        pos_mean=x.mean(0).tolist(),
        pos_scale=pos_scale,
        param_min=lo,
        param_max=hi,
        load_scale=float(np.sqrt((load**2).mean())) if load is not None and load.any() else 1.0,
        point_spacing=None if spacing is None else spacing / pos_scale,
    )
    spec = ModelSpec(
        dim=scene.dim,
        n_params=len(scene.param_names),
        n_frames=record["mesh_pos"].shape[0],
        n_observed=record["pc_pos"].shape[0],
        n_points=record["pc_pos"].shape[1],
        latent_dim=latent_dim,
        has_load=load is not None,
        point_spacing=stats.point_spacing,
    )
    return Workload(spec, stats, record, fem_s)


def _batch(w: Workload, n_context: int, n_targets: int, with_sdf: bool, with_mesh: bool):
    ctx = context_sample([w.record] * n_context, w.stats, w.spec.n_frames, with_sdf, with_mesh)
    tgt = target_sample(w.record, w.stats)
    params = torch.zeros(w.spec.n_params)
    return collate(
        [{"context": ctx, "target": tgt, "params": params, "task_id": i} for i in range(n_targets)]
    )


def _rss_mb() -> float:
    return resource.getrusage(resource.RUSAGE_SELF).ru_maxrss / 1024


def _summary(ts: Sequence[float], scale: float = 1e3) -> dict:
    a = np.asarray(ts) * scale
    return {
        "median": round(float(np.median(a)), 3),
        "min": round(float(a.min()), 3),
        "max": round(float(a.max()), 3),
    }


def synchronizer(device: torch.device) -> Callable[[], None]:
    """What a timer calls before reading the clock: on a GPU the kernels run asynchronously,
    so a time read without waiting for them measures only their launch."""
    if device.type == "cuda":
        return lambda: torch.cuda.synchronize(device)
    return lambda: None


def matmul_rate(repeats: int = 5, device: torch.device | str = "cpu") -> float:
    """GFLOP/s of one ``MATMUL`` product on ``device`` (on the CPU at the current thread
    count): the reference rate."""
    device = torch.device(device)
    sync = synchronizer(device)
    m, k, n = MATMUL
    a, b = torch.randn(m, k, device=device), torch.randn(k, n, device=device)
    a @ b
    sync()
    ts = []
    for _ in range(repeats):
        t0 = time.perf_counter()
        a @ b
        sync()
        ts.append(time.perf_counter() - t0)
    return 2 * m * k * n / float(np.median(ts)) / 1e9


def _gflops(fn: Callable[[], object]) -> float:
    from torch.utils.flop_counter import FlopCounterMode

    with FlopCounterMode(display=False) as fc:
        fn()
    return fc.get_total_flops() / 1e9


def rollout_gflops(module, batch, latent) -> float:
    """Matmul/convolution operations of one rollout (torch's FlopCounterMode), in GFLOP."""
    return _gflops(lambda: module.simulator.rollout(batch.target, latent))


def encode_gflops(module, batch) -> float:
    """Matmul/convolution/attention operations of one encoding (FlopCounterMode), in GFLOP."""
    return _gflops(lambda: module.encode(batch))


def measure(
    module,
    w: Workload,
    repeats: int = 7,
    batches: Sequence[int] = BATCHES,
    train_batch: int = 2,
    compile_rollout: bool = False,
    train_step: bool = True,
    device: torch.device | str = "cpu",
) -> dict:
    """Encode (C = 1..8), rollout per trajectory (per batch size), training step; alternating
    ``repeats`` rounds after one warm-up round. ``compile_rollout`` times the rollouts through
    ``torch.compile`` (``peach.compiled``), alternating with the eager ones
    (``rollout_eager_ms_per_trajectory``); the warm-up round then holds the compilation, which
    ``rollout_first_call_ms`` reports. ``train_step=False`` skips the training step
    (``train_step_ms`` is then None). On a ``device`` other than the CPU the module and the
    batches move there, every timed call waits for its kernels, and ``peak_device_mb`` is the
    most memory torch allocated on it."""
    device = torch.device(device)
    sync = synchronizer(device)
    module.to(device)
    if device.type == "cuda":
        torch.cuda.reset_peak_memory_stats(device)
    with_sdf = "sdf" in module.aux
    with_mesh = module.encoder.consumes == "mesh"

    def batch(n_context: int, n_targets: int, sdf: bool = False):
        return _batch(w, n_context, n_targets, sdf, with_mesh).to(device)

    enc_batches = {c: batch(c, 1) for c in CONTEXTS}
    roll_batches = {b: batch(1, b) for b in batches}
    if train_step:
        train = batch(max(CONTEXTS), train_batch, with_sdf)
        opt = torch.optim.AdamW(module.parameters(), lr=1e-4)

    @torch.no_grad()
    def encode(c: int) -> None:
        module.encode(enc_batches[c])

    with torch.no_grad():
        _, latent1 = module.encode(enc_batches[1])

    roll_fn = module.simulator.rollout
    if compile_rollout:
        from peach.compiled import compiled_rollout

        roll_fn = compiled_rollout(module.simulator)

    @torch.no_grad()
    def rollout(b: int, fn: Callable = roll_fn) -> None:
        z = None if latent1 is None else latent1.expand(b, -1)
        fn(roll_batches[b].target, z)

    def step() -> None:
        module.train()
        opt.zero_grad(set_to_none=True)
        module.losses(train)["total"].backward()
        opt.step()
        module.eval()

    jobs: dict[str, Callable[[], None]] = {f"encode_{c}": (lambda c=c: encode(c)) for c in CONTEXTS}
    jobs |= {f"rollout_{b}": (lambda b=b: rollout(b)) for b in batches}
    if compile_rollout:  # the eager rollouts alternate with the compiled ones: a fair ratio
        eager = module.simulator.rollout
        jobs |= {f"eager_rollout_{b}": (lambda b=b: rollout(b, eager)) for b in batches}
    if train_step:
        jobs["train_step"] = step
    module.eval()
    times: dict[str, list[float]] = {k: [] for k in jobs}
    first: dict[str, float] = {}
    for r in range(repeats + 1):
        for k, fn in jobs.items():
            t0 = time.perf_counter()
            fn()
            sync()
            if r:  # round 0 warms up
                times[k].append(time.perf_counter() - t0)
            else:
                first[k] = time.perf_counter() - t0
    one = roll_batches[1] if 1 in roll_batches else batch(1, 1)
    gflop = rollout_gflops(module, one, latent1)  # one trajectory
    b0 = min(batches)  # the rate at the smallest batch timed
    roll1 = float(np.median(times[f"rollout_{b0}"])) / b0
    enc_gflop = {c: encode_gflops(module, enc_batches[c]) for c in (1, max(CONTEXTS))}

    def per_trajectory(job: str) -> dict:  # median ms of ``job_<b>`` over b trajectories
        return {str(b): round(float(np.median(times[f"{job}_{b}"])) * 1e3 / b, 3) for b in batches}

    out = {
        "encode_ms": {str(c): _summary(times[f"encode_{c}"])["median"] for c in CONTEXTS},
        "encode_gflops": {str(c): round(g, 4) for c, g in enc_gflop.items()},
        "encode_gflops_per_s": {
            str(c): round(g / float(np.median(times[f"encode_{c}"])), 2)
            for c, g in enc_gflop.items()
        },
        "encode_ms_spread": {str(c): _summary(times[f"encode_{c}"]) for c in CONTEXTS},
        "rollout_ms_per_trajectory": per_trajectory("rollout"),
        "rollout_ms_spread": {str(b): _summary(times[f"rollout_{b}"]) for b in batches},
        "rollout_compiled": compile_rollout,
        "rollout_first_call_ms": {str(b): round(first[f"rollout_{b}"] * 1e3, 1) for b in batches},
        "train_step_ms": _summary(times["train_step"]) if train_step else None,
        "train_batch": train_batch,
        "rollout_gflops": round(gflop, 4),
        "rollout_gflops_per_s": round(gflop / roll1, 2),  # at batch min(batches)
        "matmul_gflops_per_s": round(matmul_rate(device=device), 2),
        "peak_rss_mb": round(_rss_mb(), 1),
        "device": str(device),
    }
    if device.type == "cuda":
        out["peak_device_mb"] = round(torch.cuda.max_memory_allocated(device) / 2**20, 1)
    if compile_rollout:
        out["rollout_eager_ms_per_trajectory"] = per_trajectory("eager_rollout")
    return out
