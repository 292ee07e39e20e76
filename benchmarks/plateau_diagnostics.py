"""Why a run sits on a loss plateau: what its simulator does with the latent, how much the
latent varies between tasks, and which losses drive the gradients.

On a run's checkpoint it measures, on the first validation episodes at C = 8, the rollout
MSE with the aggregated latent, with a zero latent, with the latents shuffled across the
batch, and of staying at the initial state; the mean magnitude of the latent and its
standard deviation across tasks; and on training batches the gradient norm each loss (the
simulation loss and each auxiliary loss at its scale) sends to the encoder, the simulator
and the auxiliary heads, beside the whole gradient's norm and the clipping threshold.

    python benchmarks/plateau_diagnostics.py RUN_DIR [--data-dir DIR] [--episodes 8] [--batches 3]
"""

from __future__ import annotations

import argparse
import json
from pathlib import Path

import torch
from omegaconf import OmegaConf

from peach.data.dataset import collate, eval_episodes
from peach.inference import load
from peach.interfaces import masked_rollout_mse
from peach.training.datamodule import EpisodeDataModule


def _norm(module: torch.nn.Module) -> float:
    return sum(float((p.grad**2).sum()) for p in module.parameters() if p.grad is not None) ** 0.5


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("run_dir")
    ap.add_argument("--data-dir", default=None, help="where the run's data lie (default: its own)")
    ap.add_argument("--checkpoint", default="last.ckpt")
    ap.add_argument("--episodes", type=int, default=8)
    ap.add_argument("--batches", type=int, default=3)
    args = ap.parse_args()
    torch.set_num_threads(1)
    torch.manual_seed(0)
    module = load(f"{args.run_dir}/checkpoints/{args.checkpoint}").module
    cfg = OmegaConf.load(f"{args.run_dir}/config.yaml")
    if args.data_dir:
        cfg.data_dir = args.data_dir
    data = EpisodeDataModule(cfg)
    data.build_datasets("sdf" in module.aux, module.encoder.consumes == "mesh")
    val = data.datasets["val"]
    out: dict = {"run": Path(args.run_dir).name, "checkpoint": args.checkpoint}
    module.eval()
    with torch.no_grad():
        eps = eval_episodes(val.store, data.n_ctx_max, data.n_ctx_max, 2)[: args.episodes]
        batch = collate([val[e] for e in eps])
        _, z = module.encode(batch)
        target = batch.target

        def mse(pred) -> float:
            return float(masked_rollout_mse(pred, target))

        still = target.mesh_pos[:, :1].expand_as(target.mesh_pos)
        out["val_mse"] = {"stay_at_x0": mse(still)}
        if z is not None:
            out["val_mse"] |= {
                "latent": mse(module.simulator.rollout(target, z)),
                "zero_latent": mse(module.simulator.rollout(target, torch.zeros_like(z))),
                "shuffled_latents": mse(module.simulator.rollout(target, z.roll(1, 0))),
            }
            out["latent_mean_abs"] = float(z.abs().mean())
            out["latent_std_across_tasks"] = float(z.std(0).mean())
        else:
            out["val_mse"]["model"] = mse(module.simulator.rollout(target, None))
    module.train()
    groups = {"encoder": module.encoder, "simulator": module.simulator, "aux": module.aux}
    loader = iter(data.train_dataloader())
    out["train_batches"] = []
    for _ in range(args.batches):
        batch = next(loader)
        losses = module.losses(batch)
        row = {"losses": {k: float(v.detach()) for k, v in losses.items()}, "grad_norm": {}}
        for name in ["sim", *module.aux]:
            scale = 1.0 if name == "sim" else module.aux[name].scale
            module.zero_grad()
            (scale * losses[name]).backward(retain_graph=True)
            row["grad_norm"][name] = {g: _norm(m) for g, m in groups.items()}
        module.zero_grad()
        losses["total"].backward()
        row["grad_norm_total"] = _norm(module)
        out["train_batches"].append(row)
    out["grad_clip"] = cfg.trainer.get("grad_clip")
    print(json.dumps(out, indent=1))


if __name__ == "__main__":
    main()
