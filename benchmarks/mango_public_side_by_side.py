"""Our MaNGO simulator against the public MaNGO code's, in one process, alternating.

    python benchmarks/mango_public_side_by_side.py --public-src PATH/mango/src \
        [--threads 1] [--repeats 5] [--mlp-layers 1] [--json FILE]

``--public-src`` is the ``src`` folder of a checkout of the public MaNGO code (the ``mango``
repository of ALRhub on GitHub, commit 4725b7f); its ``Mango`` processor is imported from
there and never copied into this project. Both simulators run at that code's Deforming Plate
setting on the graph of ``mango_side_by_side.py`` (138 nodes, 1,144 directed edges, T = 52,
15 blocks of width 128, temporal kernel 7, one Linear + activation per edge and node update,
time embedding 32, a 128-d material latent on every node), each with a Linear-ReLU-Linear
output head, one trajectory per step. A step is the forward, an MSE on the displacement,
the backward, clipping at 0.5 and AdamW; the steps of the two alternate after a warm-up
(the public code's aggregation is ``torch.compile``d, so its first call compiles).
Each also runs alone in its own process for its peak resident memory. The floating-point
operations of one step of each are counted with ``torch.utils.flop_counter``.
"""

from __future__ import annotations

import argparse
import json
import resource
import subprocess
import sys
import time
from pathlib import Path

import numpy as np
import torch
from torch import nn
from torch.utils.flop_counter import FlopCounterMode

sys.path.insert(0, str(Path(__file__).parent))
from mango_side_by_side import plate_graph, plate_target  # noqa: E402

LATENT, WIDTH, BLOCKS, KERNEL, TIME_DIM = 128, 128, 15, 7, 32


def ours(mlp_layers: int):
    """Our ``MangoSimulator`` and a step function on the plate graph."""
    from peach.data.random_batch import random_task_batch
    from peach.interfaces.spec import ModelSpec
    from peach_plugins.simulators.mango.simulator import MangoSimulator

    T, n = plate_graph()[0].shape[:2]
    spec = ModelSpec(dim=2, n_params=2, n_frames=T, n_observed=26, n_points=64, latent_dim=LATENT)
    torch.manual_seed(0)
    sim = MangoSimulator(
        spec, LATENT, width=WIDTH, n_blocks=BLOCKS, mlp_layers=mlp_layers, decoder_layers=2,
        kernel_size=KERNEL, time_dim=TIME_DIM, normalize_inputs=True,
    )  # fmt: skip
    target = plate_target(random_task_batch(spec, batch_size=1, n_context=1, n_nodes=n).target)
    latent = torch.randn(1, LATENT)
    return sim, lambda: sim.training_loss(target, latent)


def theirs(src: Path):
    """The public code's ``Mango`` processor with an output head, and a step function."""
    sys.path.insert(0, str(src))
    from mango.simulator.mango import Mango  # the public code, imported from the given path

    pos, node_type, edges, etype = plate_graph()
    T, n = pos.shape[:2]
    h = torch.cat(
        [nn.functional.one_hot(node_type, 3).float(), torch.randn(1, LATENT).expand(n, -1)], -1
    )
    rel0 = pos[0, edges[0]] - pos[0, edges[1]]
    efea = torch.cat(
        [nn.functional.one_hot(etype, 2).float(), rel0, rel0.norm(dim=-1, keepdim=True)], -1
    )
    x = pos[:1].expand(T, -1, -1).clone()
    collider = node_type == 2
    x[:, collider] = pos[:, collider]  # scripted colliders follow their path, as in that code
    v = torch.zeros_like(x)
    v[1:] = x[1:] - x[:-1]
    torch.manual_seed(0)
    net = Mango(
        n_layers=BLOCKS, h_dim=h.shape[-1], edge_feature_dim=efea.shape[-1], world_dim=2,
        latent_dim=WIDTH, activation="leakyrelu", use_hidden_layers=False, time_emb_dim=TIME_DIM,
        scatter_reduce="mean", use_time_conv=True, time_conv_type="conv_decoder",
    )  # fmt: skip
    head = nn.Sequential(nn.Linear(WIDTH, WIDTH), nn.ReLU(), nn.Linear(WIDTH, 2))
    model = nn.ModuleDict({"processor": net, "head": head})
    args = (x[None], h[None], v[None], edges, efea[None])
    want = pos[None] - x[None, :1]

    def loss():
        disp = head(net(*args))
        return ((disp - want) ** 2)[:, :, ~collider].mean()

    return model, loss


def stepper(model: nn.Module, loss_fn):
    opt = torch.optim.AdamW(model.parameters(), lr=1e-4, weight_decay=1e-4)

    def step() -> None:
        model.train()
        opt.zero_grad(set_to_none=True)
        loss_fn().backward()
        torch.nn.utils.clip_grad_norm_(model.parameters(), 0.5)
        opt.step()

    return step


def flops(loss_fn) -> float:
    fc = FlopCounterMode(display=False)
    with fc:
        loss_fn().backward()
    return fc.get_total_flops() / 1e9


def worker(which: str, threads: int, repeats: int, src: Path, mlp_layers: int) -> dict:
    torch.set_num_threads(threads)
    models = {}
    if which in ("ours", "both"):
        models["ours"] = ours(mlp_layers)
    if which in ("theirs", "both"):
        models["theirs"] = theirs(src)
    steps = {k: stepper(m, f) for k, (m, f) in models.items()}
    out: dict = {"threads": threads, "mlp_layers": mlp_layers}
    for k, (m, _f) in models.items():
        out[f"{k}_parameters"] = sum(p.numel() for p in m.parameters())
    rss0 = resource.getrusage(resource.RUSAGE_SELF).ru_maxrss / 1024
    times: dict[str, list[float]] = {k: [] for k in steps}
    for r in range(repeats + 1):
        for k, step in steps.items():
            t0 = time.perf_counter()
            step()
            if r:
                times[k].append(time.perf_counter() - t0)
    out["peak_rss_mb"] = round(resource.getrusage(resource.RUSAGE_SELF).ru_maxrss / 1024, 1)
    out["rss_before_first_step_mb"] = round(rss0, 1)
    for k, v in times.items():
        out[f"{k}_step_s"] = {"median": float(np.median(v)), "min": min(v), "max": max(v)}
    if which == "both":
        for k, (_m, f) in models.items():
            out[f"{k}_step_gflop"] = round(flops(f), 2)
        out["ratio_step"] = out["ours_step_s"]["median"] / out["theirs_step_s"]["median"]
    return out


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--public-src", type=Path, required=True,
                    help="the src folder of the public MaNGO code (holds mango/simulator/mango.py)")  # fmt: skip
    ap.add_argument("--threads", type=int, nargs="+", default=[1])
    ap.add_argument("--repeats", type=int, default=5)
    ap.add_argument("--mlp-layers", type=int, default=1)
    ap.add_argument("--json", type=Path, default=None)
    ap.add_argument("--worker", default=None, help=argparse.SUPPRESS)
    ap.add_argument("--worker-threads", type=int, default=1, help=argparse.SUPPRESS)
    a = ap.parse_args()
    if not (a.public_src / "mango" / "simulator" / "mango.py").is_file():
        ap.error(f"--public-src {a.public_src}: expected mango/simulator/mango.py under it")
    if a.worker:
        print(json.dumps(worker(a.worker, a.worker_threads, a.repeats, a.public_src, a.mlp_layers)))
        return
    runs = []
    for th in a.threads:
        for which in ("both", "ours", "theirs"):  # alternating timing, then memory alone
            cmd = [sys.executable, __file__, "--public-src", str(a.public_src), "--worker", which,
                   "--worker-threads", str(th), "--repeats", str(a.repeats if which == "both" else 1),
                   "--mlp-layers", str(a.mlp_layers)]  # fmt: skip
            out = subprocess.run(cmd, check=True, capture_output=True, text=True)
            runs.append({"mode": which, **json.loads(out.stdout.strip().splitlines()[-1])})
    for r in runs:
        if r["mode"] == "both":
            print(
                f"{r['threads']} thread(s): ours {r['ours_step_s']['median']:.2f} s, public "
                f"{r['theirs_step_s']['median']:.2f} s a step (ratio {r['ratio_step']:.2f}); "
                f"{r['ours_step_gflop']:.0f} / {r['theirs_step_gflop']:.0f} GFLOP; parameters "
                f"{r['ours_parameters']:,} / {r['theirs_parameters']:,}"
            )
        else:
            print(
                f"{r['threads']} thread(s), {r['mode']} alone: peak RSS {r['peak_rss_mb'] / 1024:.2f} GB"
            )
    if a.json:
        a.json.parent.mkdir(parents=True, exist_ok=True)
        a.json.write_text(json.dumps({"runs": runs}, indent=1) + "\n")


if __name__ == "__main__":
    main()
