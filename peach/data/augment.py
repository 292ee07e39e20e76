"""Training-time point-cloud augmentation that mimics depth-sensor artifacts (paper, Sec. 3):
multi-scale Gaussian noise, structured region dropout (cut-out) and sporadic outlier points."""

from __future__ import annotations

from dataclasses import dataclass, replace

import torch

from peach.data.batch import ContextBatch


@dataclass(frozen=True)
class Augment:
    """All lengths in normalised coordinates (the training split's position scale).

    noise: per context a standard deviation drawn log-uniformly from ``noise_std`` (so the
      batch mixes clean and noisy sensors), added to every point.
    cut-out: with probability ``dropout_prob`` a context loses every point within a radius
      U(``dropout_radius``) of a random point, in every frame (an occluder fixed in space);
      the lost points are replaced by copies of surviving points of the same frame, so P
      stays fixed.
    sporadic: each point is replaced with probability ``sporadic_fraction`` by a point drawn
      uniformly from the context's bounding box (labelled object).
    """

    enabled: bool = True
    noise_std: tuple[float, float] = (1e-3, 1e-2)
    dropout_prob: float = 0.5
    dropout_radius: tuple[float, float] = (0.05, 0.25)
    sporadic_fraction: float = 0.01

    def __call__(self, ctx: ContextBatch) -> ContextBatch:
        if not self.enabled:
            return ctx
        pc = ctx.pc_pos  # [B, C, K, P, D]
        B, C, K, P, D = pc.shape
        dev = pc.device
        lo, hi = (torch.log(torch.tensor(s)) for s in self.noise_std)
        std = torch.exp(lo + (hi - lo) * torch.rand(B, C, 1, 1, 1, device=dev))
        pc = pc + std * torch.randn_like(pc)

        flat = pc.reshape(B, C, K * P, D)
        pick = torch.randint(K * P, (B, C), device=dev)
        centre = torch.gather(flat, 2, pick[..., None, None].expand(B, C, 1, D))  # [B, C, 1, D]
        r0, r1 = self.dropout_radius
        radius = r0 + (r1 - r0) * torch.rand(B, C, 1, device=dev)
        apply = torch.rand(B, C, 1, device=dev) < self.dropout_prob
        drop = ((flat - centre).norm(dim=-1) < radius) & apply  # [B, C, K*P]
        drop = drop.reshape(B * C * K, P)
        keep_w = (~drop).float()
        keep_w[keep_w.sum(1) == 0] = 1.0  # a frame fully inside the region keeps itself
        src = torch.multinomial(keep_w, P, replacement=True)  # [BCK, P]
        frames = pc.reshape(B * C * K, P, D)
        filled = torch.gather(frames, 1, src[..., None].expand(-1, -1, D))
        frames = torch.where(drop[..., None], filled, frames)
        types = ctx.pc_type.reshape(B * C * K, P)
        types = torch.where(drop, torch.gather(types, 1, src), types)

        pts = frames.reshape(B, C, K * P, D)
        bmin, bmax = pts.amin(2, keepdim=True), pts.amax(2, keepdim=True)
        uniform = bmin + (bmax - bmin) * torch.rand_like(pts)
        spor = torch.rand(B, C, K * P, device=dev) < self.sporadic_fraction
        pts = torch.where(spor[..., None], uniform, pts)
        types = torch.where(spor.reshape(B * C * K, P), torch.zeros_like(types), types)
        return replace(ctx, pc_pos=pts.reshape(B, C, K, P, D), pc_type=types.reshape(B, C, K, P))
