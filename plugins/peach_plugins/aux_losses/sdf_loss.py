"""Auxiliary signed-distance (SDF) prediction from the encoder's patch tokens (PEACH).

For every SDF query ``q`` of an observed frame (``ContextBatch.sdf_query`` at the frame time
``pc_time``), in the encoder's space-time scaling ``(x, tau * t)``:

1. the ``n_neighbours`` (K_sdf, default 8) nearest patch tokens of the *same context* in
   space-time;
2. per neighbour j: ``e_j = MLP([FF(q - p_j), token_j])`` with ``p_j`` the token's centre;
3. logit ``a_j = w . e_j - softplus(s) * |q - p_j| / mean_j |q - p_j|`` (learned scale, init 1);
4. ``pred = tanh(MLP(sum_j softmax(a)_j e_j))`` in (-1, 1);
5. target ``tanh(alpha * sdf)`` (``alpha = 10`` on normalised coordinates: a distance of 0.1
   maps to 0.76, beyond ~0.3 it saturates, so the target is a truncated SDF that tends to an
   occupancy as alpha grows); smooth-L1 loss with ``smooth_l1_beta``.

``query_frames="encoder"`` (default) keeps the queries of the frames the encoder built its
tokens from (``EncoderOutput.frames``; with ``frame_stride`` 4 three frames in four have no
tokens, and their queries would be answered from tokens of other times); ``"all"`` uses every
observed frame's queries.

Padded contexts are left out.  In training, at most ``max_queries`` random queries per context
(of its K * Q) are used; in eval mode all of them (or ``eval_max_queries``, drawn the same way).
``tau`` must be the encoder's (the trainer passes it), ``token_dim`` its token width.
"""

from __future__ import annotations

import math

import torch
import torch.nn.functional as F
from torch import Tensor, nn

from peach.data.batch import TaskBatch
from peach.errors import ConfigError, DataError
from peach.interfaces.aux_loss import AuxLoss
from peach.interfaces.encoder import EncoderOutput
from peach.interfaces.spec import ModelSpec
from peach_plugins.encoders.peach_encoder.patches import batched_gather, knn
from peach_plugins.nn.fourier import FourierFeatures
from peach_plugins.nn.mlp import mlp

QUERY_FRAMES = ("encoder", "all")


class SdfLoss(AuxLoss):
    requires = "tokens"

    def __init__(
        self,
        spec: ModelSpec,
        latent_dim: int,
        scale: float = 0.5,
        tau: float = 16.0,
        token_dim: int = 128,
        n_neighbours: int = 8,
        alpha: float = 10.0,
        max_queries: int | None = 256,
        eval_max_queries: int | None = None,
        hidden: int = 128,
        n_frequencies: int = 8,
        lambda_min: float = 0.02,
        lambda_max: float = 4.0,
        smooth_l1_beta: float = 0.1,
        activation: str = "gelu",
        query_frames: str = "encoder",
    ) -> None:
        super().__init__(spec, latent_dim, scale)
        if query_frames not in QUERY_FRAMES:
            raise ConfigError(
                f"aux.losses.sdf.query_frames must be one of {QUERY_FRAMES}, got {query_frames!r}"
            )
        self.query_frames = query_frames
        self.tau = float(tau)
        self.token_dim = int(token_dim)
        self.n_neighbours = int(n_neighbours)
        self.alpha = float(alpha)
        self.max_queries = max_queries
        self.eval_max_queries = eval_max_queries
        self.smooth_l1_beta = float(smooth_l1_beta)
        self.rel_ff = FourierFeatures(spec.dim + 1, n_frequencies, lambda_min, lambda_max)
        self.embed = mlp(self.rel_ff.out_dim + token_dim, hidden, hidden, activation)
        self.score = nn.Linear(hidden, 1)
        # softplus(raw) = 1 at init: the distance bias starts at one logit per mean distance
        self.dist_scale_raw = nn.Parameter(torch.tensor(math.log(math.e - 1.0)))
        self.decode = mlp(hidden, 1, hidden, activation)
        self._last: dict[str, Tensor] = {}

    def _queries(
        self, batch: TaskBatch, rows: Tensor, frames: Tensor | None = None
    ) -> tuple[Tensor, Tensor]:
        """Space-time queries ``[G, K'*Q, D+1]`` and targets ``[G, K'*Q]`` of the real
        contexts, on the observed frames ``frames [K']`` (None: all K)."""
        ctx = batch.context
        if ctx.sdf_query is None or ctx.sdf_value is None:
            raise DataError("the sdf aux loss needs sdf_query and sdf_value in the context batch")
        q, v, time = ctx.sdf_query, ctx.sdf_value, ctx.pc_time  # [B, C, K, Q, D], [B, C, K, Q]
        if frames is not None:
            q, v, time = q[:, :, frames], v[:, :, frames], time[:, :, frames]
        b, c, k, nq, d = q.shape
        t = (time.to(q.dtype) * self.tau)[..., None, None].expand(b, c, k, nq, 1)
        qst = torch.cat([q, t], dim=-1).reshape(b * c, k * nq, d + 1).index_select(0, rows)
        target = torch.tanh(self.alpha * v.to(q.dtype)).reshape(b * c, k * nq)
        return qst, target.index_select(0, rows)

    def predict(self, tokens: Tensor, token_pos: Tensor, queries: Tensor) -> Tensor:
        """Per-context prediction: ``tokens [G, M, d]``, ``token_pos [G, M, D+1]``,
        ``queries [G, n, D+1]`` (space-time) -> ``[G, n]`` in (-1, 1)."""
        nbr = knn(queries, token_pos, self.n_neighbours)  # [G, n, k]
        rel = queries.unsqueeze(2) - batched_gather(token_pos, nbr)  # [G, n, k, D+1]
        dist = rel.norm(dim=-1)  # [G, n, k]
        e = self.embed(torch.cat([self.rel_ff(rel), batched_gather(tokens, nbr)], dim=-1))
        norm_dist = dist / (dist.mean(dim=-1, keepdim=True) + 1e-6)
        logits = self.score(e).squeeze(-1) - F.softplus(self.dist_scale_raw) * norm_dist
        w = torch.softmax(logits, dim=-1)
        agg = (w.unsqueeze(-1) * e).sum(dim=-2)
        return torch.tanh(self.decode(agg).squeeze(-1))

    def forward(self, enc: EncoderOutput, latent: Tensor | None, batch: TaskBatch) -> Tensor:
        if enc.tokens is None or enc.token_pos is None:
            raise ConfigError("the sdf aux loss needs an encoder that returns patch tokens")
        b, c, m, dt = enc.tokens.shape
        if dt != self.token_dim:
            raise ConfigError(
                f"sdf aux loss built for token_dim {self.token_dim}, encoder gives {dt}"
            )
        rows = batch.context.mask.reshape(-1).nonzero().squeeze(1)
        if rows.numel() == 0:  # no real context: nothing to supervise
            return enc.tokens.sum() * 0.0
        tokens = enc.tokens.reshape(b * c, m, dt).index_select(0, rows)
        token_pos = enc.token_pos.detach().reshape(b * c, m, -1).index_select(0, rows)
        frames = enc.frames if self.query_frames == "encoder" else None
        queries, target = self._queries(batch, rows, frames)
        limit = self.max_queries if self.training else self.eval_max_queries
        if limit is not None and 0 < limit < queries.shape[1]:
            sel = torch.rand(queries.shape[:2], device=queries.device).argsort(dim=1)[:, :limit]
            queries, target = batched_gather(queries, sel), batched_gather(target, sel)
        pred = self.predict(tokens, token_pos, queries)
        loss = F.smooth_l1_loss(pred, target, beta=self.smooth_l1_beta)
        self._last = {"sdf_loss": loss.detach(), "sdf_mae": (pred - target).abs().mean().detach()}
        return loss

    def metrics(self) -> dict[str, float]:
        return {k: float(v) for k, v in self._last.items()}
