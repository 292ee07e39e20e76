"""The LightningModule, assembled from registry names."""

from __future__ import annotations

import inspect
from dataclasses import replace
from typing import Any

import lightning as L
import torch
from torch import Tensor, nn

from peach.data.augment import Augment
from peach.data.batch import TaskBatch
from peach.errors import ConfigError
from peach.interfaces import EncoderOutput, ModelSpec, masked_rollout_mse
from peach.registry import AGGREGATORS, AUX_LOSSES, ENCODERS, SIMULATORS

ENCODER_FACTS = ("tau", "token_dim")


class NonFiniteLossError(FloatingPointError):
    pass


def aux_mismatch(
    aux_name: str, aux_cls: type, encoder_cls: type, encoder_name: str, has_latent: bool
) -> str | None:
    """Why aux loss ``aux_name`` cannot train with the encoder, naming the aux settings that
    fit it; None when it can.  Checked before any data is built, and again on the model."""
    need = getattr(aux_cls, "requires", "latent")
    if need == "latent" and not has_latent:
        return (
            f"aux loss {aux_name!r} needs a latent, but encoder {encoder_name!r} provides none; "
            "use aux=none with this encoder"
        )
    if need == "tokens" and not getattr(encoder_cls, "returns_tokens", False):
        fits = "aux=param or aux=none" if has_latent else "aux=none"
        return (
            f"aux loss {aux_name!r} needs point-cloud patch tokens, but encoder {encoder_name!r} "
            f"returns none (its class sets returns_tokens = False); use {fits}"
        )
    return None


def _accepted(cls: type, kwargs: dict) -> dict:
    """Keep only keyword arguments ``cls`` accepts (a shared knob like tau may not apply)."""
    params = inspect.signature(cls.__init__).parameters
    if any(p.kind is p.VAR_KEYWORD for p in params.values()):
        return kwargs
    return {k: v for k, v in kwargs.items() if k in params}


class PeachModule(L.LightningModule):
    """Encoder -> aggregator -> simulator (+ aux losses), trained end to end.

    ``model_cfg`` = {"encoder": {"name", "hparams"}, "aggregator": {...}, "simulator": {...},
    "aux": {name: {"scale", ...}}}; ``optim`` = {"lr", "weight_decay", "max_steps",
    "lr_schedule", "aux_start_step", "aux_ramp_steps"}; ``stats`` are the training split's normalisation statistics.  All are plain
    dicts so that checkpoints load with ``torch.load(..., weights_only=True)``.
    """

    def __init__(
        self,
        model_cfg: dict,
        spec: dict,
        stats: dict,
        optim: dict,
        detect_nan: bool = True,
        augment: dict | None = None,
    ) -> None:
        super().__init__()
        self.save_hyperparameters()
        self.spec = ModelSpec(**spec)
        enc = model_cfg["encoder"]
        self.encoder = ENCODERS.get(enc["name"])(self.spec, **dict(enc.get("hparams") or {}))
        d = self.encoder.latent_dim
        agg = model_cfg["aggregator"]
        self.aggregator = (
            AGGREGATORS.get(agg["name"])(self.spec, **dict(agg.get("hparams") or {}))
            if d > 0
            else None
        )
        sim = model_cfg["simulator"]
        self.simulator = SIMULATORS.get(sim["name"])(
            self.spec, latent_dim=d, **dict(sim.get("hparams") or {})
        )
        self.aux = nn.ModuleDict()
        for name, kw in (model_cfg.get("aux") or {}).items():
            cls = AUX_LOSSES.get(name)
            problem = aux_mismatch(name, cls, type(self.encoder), enc["name"], d > 0)
            if problem:
                raise ConfigError(problem)
            # encoder facts an aux head must match (space-time scaling, token width)
            extra = {
                k: getattr(self.encoder, k)
                for k in ENCODER_FACTS
                if getattr(self.encoder, k, None) is not None
            }
            self.aux[name] = cls(self.spec, latent_dim=d, **_accepted(cls, {**extra, **kw}))
        self.optim = optim
        self.detect_nan = detect_nan
        # sensor-artifact augmentation applies to point-cloud encoders, in training only
        aug = dict(augment or {"enabled": False})
        aug["enabled"] = bool(aug.get("enabled", True)) and self.encoder.consumes == "points"
        self.augment = Augment(
            **{k: tuple(v) if isinstance(v, list) else v for k, v in aug.items()}
        )

    # ---- model ---------------------------------------------------------------------------
    def encode(self, batch: TaskBatch) -> tuple[EncoderOutput, Tensor | None]:
        enc = self.encoder(batch)
        latent = None
        if enc.latents is not None:
            latent = self.aggregator(enc.latents, batch.context.mask)
        return enc, latent

    def forward(self, batch: TaskBatch) -> Tensor:
        _, latent = self.encode(batch)
        return self.simulator.rollout(batch.target, batch.target_latent(latent))

    def aux_factor(self, step: int) -> float:
        """The aux losses' factor at optimiser step ``step``: 0 before ``aux_start_step``, then
        a linear ramp to 1 over ``aux_ramp_steps`` (both 0 by default: always 1)."""
        start = int(self.optim.get("aux_start_step", 0))
        ramp = int(self.optim.get("aux_ramp_steps", 0))
        if step < start:
            return 0.0
        return 1.0 if ramp <= 0 else min(1.0, (step - start + 1) / ramp)

    def losses(self, batch: TaskBatch, aux_factor: float = 1.0) -> dict[str, Tensor]:
        enc, latent = self.encode(batch)
        out = {"sim": self.simulator.training_loss(batch.target, batch.target_latent(latent))}
        total = out["sim"]
        for name, aux in self.aux.items():
            out[name] = aux(enc, latent, batch)
            # a factor of 0 still computes the aux losses, so every parameter gets a gradient
            # (zero) and data-parallel gradient buckets stay the same every step
            total = total + (aux_factor * aux.scale) * out[name]
        out["total"] = total
        return out

    # ---- Lightning hooks -----------------------------------------------------------------
    def transfer_batch_to_device(self, batch: Any, device: torch.device, dataloader_idx: int):
        return batch.to(device)

    def training_step(self, batch: TaskBatch, batch_idx: int) -> Tensor:
        if self.augment.enabled:
            batch = replace(batch, context=self.augment(batch.context))
        factor = self.aux_factor(self.global_step)
        losses = self.losses(batch, aux_factor=factor)
        if self.detect_nan and not torch.isfinite(losses["total"]):
            raise NonFiniteLossError(
                f"non-finite training loss ({ {k: float(v.detach()) for k, v in losses.items()} }) at step "
                f"{self.global_step}, batch of task ids {batch.task_id.tolist()}"
            )
        B = batch.task_id.numel()
        for k, v in losses.items():
            self.log(f"train/{k}_loss", v, batch_size=B, prog_bar=k == "total")
        self.log("train/context_size", float(batch.context.size), batch_size=B)
        if len(self.aux):
            self.log("train/aux_factor", factor, batch_size=B)
        return losses["total"]

    def validation_step(self, batch: TaskBatch, batch_idx: int) -> None:
        mse = masked_rollout_mse(self(batch), batch.target)
        # every data-parallel process validates on the whole split, so the mean over processes
        # is the metric itself; sync_dist keeps Lightning's checkpointing consistent across them
        self.log(
            "val/rollout_mse",
            mse,
            batch_size=batch.task_id.numel(),
            prog_bar=True,
            sync_dist=True,
        )

    def configure_optimizers(self):
        params = list(self.parameters())
        # the fused kernel: ~2x less optimiser time per CPU step than the foreach one
        fused = all(p.device.type in ("cpu", "cuda") and p.is_floating_point() for p in params)
        opt = torch.optim.AdamW(
            params,
            lr=self.optim["lr"],
            weight_decay=self.optim["weight_decay"],
            fused=fused or None,
        )
        if self.optim.get("lr_schedule", "constant") == "cosine":
            sched = torch.optim.lr_scheduler.CosineAnnealingLR(
                opt, T_max=max(int(self.optim["max_steps"]), 1), eta_min=0.05 * self.optim["lr"]
            )
            return {"optimizer": opt, "lr_scheduler": {"scheduler": sched, "interval": "step"}}
        return opt

    def n_params(self) -> dict[str, int]:
        def count(m: nn.Module | None) -> int:
            return sum(p.numel() for p in m.parameters()) if m is not None else 0

        enc = count(self.encoder) + count(self.aggregator)
        sim, aux = count(self.simulator), count(self.aux)
        return {"encoder": enc, "simulator": sim, "aux": aux, "total": enc + sim + aux}
