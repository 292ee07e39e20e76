"""``MgnSimulator``: MeshGraphNets, the step-based baseline (frame t -> frame t+1).

One step, on the static mesh graph of the sample:

* node inputs: velocity ``x_t - x_{t-1}`` (zero at t = 0), node-type one-hot, the task latent
  broadcast to every node (when ``latent_dim > 0``), the known load ``node_load[t]`` (when the
  spec ``has_load``);
* edge inputs: relative world position ``x_t[src] - x_t[dst]`` and its norm, relative mesh
  position ``x_0[src] - x_0[dst]`` and its norm, edge-type one-hot (mesh / collider proximity);
* encoder MLP + LayerNorm for nodes and edges, ``n_blocks`` residual message-passing blocks
  (``e' = LN(MLP([e, h_src, h_dst])) + e``, ``h' = LN(MLP([h, mean_in(e')])) + h``), decoder
  MLP -> the next velocity ``v_{t+1} = x_{t+1} - x_t`` per node;  ``x_{t+1} = x_t + v_{t+1}``.

Design choices:

* **Target: next velocity**, not acceleration.  The scenes are quasi-static (the deformation
  follows the collider / load, inertia is negligible), so ``v_{t+1}`` is a smooth function of
  the current state and the driving motion, while the acceleration is a small, noisy second
  difference.  This is MeshGraphNets' choice for its quasi-static deforming-plate scene too.
* **Mean aggregation** of incoming edges (as PEACH's simulators): node degrees vary with the
  collider proximity edges, and a mean keeps the message scale independent of the degree.
* **Normalisation**: online MGN-style normalisers (``OnlineNormalizer``, buffers in the
  ``state_dict``) for the continuous node inputs (velocity, load), the world-space and the
  mesh-space edge inputs and the output velocity.  Statistics are accumulated while the module
  is in training mode, for the first ``normalizer_steps`` calls of ``training_loss``, over real
  nodes / kept edges (the output over predicted nodes only).  One-hot codes and the learned
  latent are fed unnormalised.
* **Training noise** (MGN): Gaussian noise of std ``noise_std`` (normalised coordinates) is
  added to the current positions of the predicted nodes (types 0 and 3).  With
  ``noise_on_prev`` (default) the previous positions get the *same* noise draw, so the input
  velocity stays clean and only the geometry is perturbed, which mimics the slowly drifting
  position error of a rollout; with ``noise_on_prev=False`` only the current positions are
  perturbed (MGN's public code), which corrupts the input velocity by the noise as well.  At
  t = 0 the velocity is zero either way, exactly as in the rollout.  The target is the clean
  next state, i.e. the target velocity ``x_{t+1} - (x_t + noise)`` also undoes the noise.
* **Rigid bodies** (type 3) move by translation only: their predicted velocities are replaced
  by the mean over the sample's rigid nodes, in training and in the rollout alike.  The mean
  is taken on the normalised output, which is the same thing (the normaliser is affine).

Internal layout as in MaNGO: nodes flattened over the batch (M = B * N), node-major features
[M, K, W] where K is the number of frames processed at once (the sampled training frames, or 1
in the rollout); edges are the kept (real) edges only, [E', K, W].  Padded nodes and edges are
dropped or masked everywhere, so they never change the prediction for real nodes.
"""

from __future__ import annotations

from dataclasses import dataclass

import torch
from torch import Tensor, nn

from peach.data.batch import TargetBatch
from peach.interfaces.simulator import Simulator
from peach.interfaces.spec import ModelSpec
from peach_plugins.nn.normalizer import OnlineNormalizer
from peach_plugins.simulators.mango.blocks import MLP, MessagePassingBlock, mlp_tail
from peach_plugins.simulators.mango.features import SplitLinear
from peach_plugins.simulators.mango.graph_ops import FlatGraph, flatten_graph, gather

CLAMPED, COLLIDER, RIGID = 1, 2, 3
N_EDGE_TYPES = 2  # 0 mesh edge, 1 collider-object proximity edge


class InputEncoder(nn.Module):
    """MLP (``mlp_layers`` Linears, hidden ``width``) followed by a LayerNorm.

    The first Linear is a ``SplitLinear`` over named input groups, so the caller adds the
    per-node (or per-edge) static part once and broadcasts it over the frames instead of
    concatenating [.., K, F_in] inputs.
    """

    def __init__(self, sizes: dict[str, int], width: int, mlp_layers: int, activation: str):
        super().__init__()
        if mlp_layers < 1:
            raise ValueError("mlp_layers must be >= 1")
        self.first = SplitLinear(sizes, width)
        self.tail = mlp_tail(width, width, mlp_layers, activation)
        self.norm = nn.LayerNorm(width)

    def forward(self, first_out: Tensor) -> Tensor:
        """``first_out``: the first Linear's output (sum of the groups' contributions + bias)."""
        return self.norm(self.tail(first_out))


@dataclass
class _Graph:
    """What one batch's steps share: the graph and the frame-independent encoder parts."""

    graph: FlatGraph
    B: int
    N: int
    node_static: Tensor  # [M, 1, W]: type one-hot + latent + bias of the first node Linear
    edge_static: Tensor  # [E', 1, W]: type one-hot + mesh-space part + bias of the edge Linear
    rigid: Tensor | None  # [B, N] bool real rigid nodes, None when there are none


class MgnSimulator(Simulator):
    """MeshGraphNets conditioned on a task latent; see the module docstring for the details.

    ``mlp_layers`` counts the Linear layers of every MLP (hidden width ``width``); encoders and
    processor MLPs end in a LayerNorm, the decoder does not.  ``steps_per_sample`` frames are
    drawn per sample and training step (distinct when the trajectory is long enough), uniformly
    from the transitions t -> t+1, t = 0..T-2.
    """

    def __init__(
        self,
        spec: ModelSpec,
        latent_dim: int,
        width: int = 128,
        n_blocks: int = 15,
        mlp_layers: int = 2,
        noise_std: float = 7e-4,
        steps_per_sample: int = 4,
        normalizer_steps: int = 1000,
        activation: str = "leaky_relu",  # as the MaNGO blocks (the paper's baselines share them)
        noise_on_prev: bool = True,
    ) -> None:
        super().__init__(spec, latent_dim)
        if steps_per_sample < 1:
            raise ValueError("steps_per_sample must be >= 1")
        if noise_std < 0:
            raise ValueError("noise_std must be >= 0")
        D = spec.dim
        self.width = width
        self.noise_std = float(noise_std)
        self.steps_per_sample = steps_per_sample
        self.noise_on_prev = noise_on_prev
        n_dyn = D * (2 if spec.has_load else 1)  # velocity (+ load)
        self.node_normalizer = OnlineNormalizer(n_dyn, normalizer_steps)
        self.world_edge_normalizer = OnlineNormalizer(D + 1, normalizer_steps)
        self.mesh_edge_normalizer = OnlineNormalizer(D + 1, normalizer_steps)
        self.output_normalizer = OnlineNormalizer(D, normalizer_steps)
        self.node_encoder = InputEncoder(
            {"dyn": n_dyn, "type": spec.n_node_types, "latent": latent_dim},
            width,
            mlp_layers,
            activation,
        )
        self.edge_encoder = InputEncoder(
            {"world": D + 1, "mesh": D + 1, "type": N_EDGE_TYPES}, width, mlp_layers, activation
        )
        self.blocks = nn.ModuleList(
            MessagePassingBlock(width, mlp_layers, activation) for _ in range(n_blocks)
        )
        self.decoder = MLP(width, width, D, mlp_layers, activation)

    # ---- public API ----------------------------------------------------------------------
    def training_loss(self, target: TargetBatch, latent: Tensor | None) -> Tensor:
        """One-step MSE on the normalised next velocity of predicted nodes, with input noise.

        Per sample: ``steps_per_sample`` frames t, noise on the predicted nodes' current (and,
        with ``noise_on_prev``, previous) positions, target velocity ``x_{t+1} - x~_t``.  The
        error is averaged over the sample's predicted nodes, dims and frames, then over samples.
        In training mode the normalisers accumulate the batch statistics first.
        """
        pos, load, latent = self._check(target, latent)
        B, T, N, D = pos.shape
        if T < 2:
            raise ValueError("training_loss needs at least two frames")
        k = self.steps_per_sample
        if k <= T - 1:  # distinct frames per sample
            t_idx = torch.rand(B, T - 1, device=pos.device).argsort(dim=1)[:, :k]
        else:
            t_idx = torch.randint(0, T - 1, (B, k), device=pos.device)
        b_idx = torch.arange(B, device=pos.device)[:, None]
        x_t = pos[b_idx, t_idx]  # [B, k, N, D]
        x_prev = pos[b_idx, (t_idx - 1).clamp_min(0)]
        x_next = pos[b_idx, t_idx + 1]
        predicted = target.predicted  # [B, N]
        if self.noise_std > 0:
            noise = torch.randn_like(x_t) * self.noise_std
            noise = torch.where(predicted[:, None, :, None], noise, torch.zeros_like(noise))
            x_t = x_t + noise
            if self.noise_on_prev:
                x_prev = x_prev + noise
        first = (t_idx == 0)[:, :, None, None]
        x_prev = torch.where(first, x_t, x_prev)  # zero velocity at t = 0, as in the rollout
        target_vel = x_next - x_t  # the clean next state from the noisy current one
        if load is not None:
            load = self._flat(load[b_idx, t_idx])

        graph, mesh_rel = self._graph_inputs(target, pos)
        dyn, world = self._step_inputs(self._flat(x_t), self._flat(x_prev), load, graph)
        target_vel = self._flat(target_vel)  # [M, k, D]
        if self.training:
            node_rows = target.node_mask.reshape(-1, 1).expand(-1, k)
            self.node_normalizer.update(dyn, node_rows)
            self.world_edge_normalizer.update(world)
            self.mesh_edge_normalizer.update(mesh_rel)
            self.output_normalizer.update(target_vel, predicted.reshape(-1, 1).expand(-1, k))
        ctx = self._context(target, latent, graph, mesh_rel)
        out = self._process(ctx, dyn, world)  # [M, k, D] normalised
        err = (out - self.output_normalizer(target_vel)).square().view(B, N, k, D)
        w = predicted[:, :, None, None]
        err = torch.where(w, err, torch.zeros_like(err))
        denom = (predicted.sum(1) * (k * D)).clamp_min(1).to(err.dtype)
        return (err.sum(dim=(1, 2, 3)) / denom).mean()

    def rollout(self, target: TargetBatch, latent: Tensor | None) -> Tensor:
        """Autoregressive prediction [B, T, N, D] from frame 0; known nodes imposed every step."""
        pos, load, latent = self._check(target, latent)
        B, T, N, D = pos.shape
        ctx = self._context(target, latent, *self._graph_inputs(target, pos))
        node_type = torch.where(target.node_mask, target.node_type, 0)[:, :, None]  # [B, N, 1]
        clamped, collider = node_type == CLAMPED, node_type == COLLIDER
        real = target.node_mask[:, :, None]
        mean, std = self.output_normalizer.mean, self.output_normalizer.std
        x0 = pos[:, 0]  # [B, N, D], padding zeroed
        x_prev = x_cur = x0
        frames = [x0]
        for t in range(T - 1):
            load_t = None if load is None else load[:, t].reshape(B * N, 1, D)
            dyn, world = self._step_inputs(
                x_cur.reshape(B * N, 1, D), x_prev.reshape(B * N, 1, D), load_t, ctx.graph
            )
            out = self._process(ctx, dyn, world)  # [M, 1, D]
            vel = (out * std.to(out.dtype) + mean.to(out.dtype)).view(B, N, D).to(pos.dtype)
            x_next = x_cur + vel
            x_next = torch.where(clamped, x0, torch.where(collider, pos[:, t + 1], x_next))
            x_next = torch.where(real, x_next, x0)
            frames.append(x_next)
            x_prev, x_cur = x_cur, x_next
        pred = torch.stack(frames, dim=1)
        pred = torch.where(real[:, None], pred, target.mesh_pos[:, :1].to(pred.dtype))
        return self.impose_known(pred, target)

    def predict_velocity(
        self,
        target: TargetBatch,
        latent: Tensor | None,
        x_cur: Tensor,
        x_prev: Tensor,
        load: Tensor | None = None,
    ) -> Tensor:
        """The one-step model: next velocities [B, K, N, D] for K given frames of each sample.

        ``x_cur`` / ``x_prev`` [B, K, N, D] are the current and previous positions (pass the
        same tensor twice for a zero input velocity), ``load`` [B, K, N, D] the known load when
        the spec has one.  The graph, node types and x0 come from ``target``.  Rigid nodes get
        their sample's common velocity.  Does not touch the normalisers.
        """
        pos, _, latent = self._check(target, latent)
        B, _, N, D = pos.shape
        K = x_cur.shape[1]
        if self.spec.has_load and load is None:
            raise ValueError("the spec has_load: pass the load of the frames")
        load = None if load is None else self._flat(load.to(pos.dtype))
        graph, mesh_rel = self._graph_inputs(target, pos)
        dyn, world = self._step_inputs(
            self._flat(x_cur.to(pos.dtype)), self._flat(x_prev.to(pos.dtype)), load, graph
        )
        out = self._process(self._context(target, latent, graph, mesh_rel), dyn, world)
        vel = self.output_normalizer.inverse(out)  # [M, K, D]
        return vel.view(B, N, K, D).transpose(1, 2)

    # ---- internals -----------------------------------------------------------------------
    def _check(
        self, target: TargetBatch, latent: Tensor | None
    ) -> tuple[Tensor, Tensor | None, Tensor | None]:
        """Positions and load with padded nodes zeroed (finite, so that no NaN in padding can
        reach a gradient) and the validated latent."""
        pos = target.mesh_pos
        B, _, _, D = pos.shape
        if D != self.spec.dim:
            raise ValueError(f"mesh_pos has dimension {D}, the spec says {self.spec.dim}")
        if self.spec.has_load and target.node_load is None:
            raise ValueError("the spec has_load but target.node_load is None")
        if self.latent_dim > 0:
            if latent is None or latent.shape != (B, self.latent_dim):
                got = None if latent is None else tuple(latent.shape)
                raise ValueError(f"expected a latent of shape {(B, self.latent_dim)}, got {got}")
            latent = latent.to(pos.dtype)
        else:
            latent = None
        real = target.node_mask[:, None, :, None]
        pos = torch.where(real, pos, torch.zeros_like(pos))
        load = None
        if self.spec.has_load:
            load = target.node_load.to(pos.dtype)
            load = torch.where(real, load, torch.zeros_like(load))
        return pos, load, latent

    @staticmethod
    def _flat(x: Tensor) -> Tensor:
        """[B, K, N, F] -> node-major [B * N, K, F]."""
        B, K, N, F_ = x.shape
        return x.transpose(1, 2).reshape(B * N, K, F_)

    @staticmethod
    def _with_norm(rel: Tensor) -> Tensor:
        return torch.cat([rel, torch.linalg.vector_norm(rel, dim=-1, keepdim=True)], dim=-1)

    def _graph_inputs(self, target: TargetBatch, pos: Tensor) -> tuple[FlatGraph, Tensor]:
        """The kept-edge graph and the raw mesh-space edge features [E', D + 1] (from x0)."""
        graph = flatten_graph(target.edges, target.edge_mask, target.node_mask)
        x0 = pos[:, 0].reshape(-1, pos.shape[-1])  # [M, D]
        return graph, self._with_norm(gather(x0, graph.src) - gather(x0, graph.dst))

    def _step_inputs(
        self, x_cur: Tensor, x_prev: Tensor, load: Tensor | None, graph: FlatGraph
    ) -> tuple[Tensor, Tensor]:
        """Raw node features [M, K, n_dyn] and world-space edge features [E', K, D + 1]."""
        vel = x_cur - x_prev
        dyn = vel if load is None else torch.cat([vel, load], dim=-1)
        world = self._with_norm(gather(x_cur, graph.src) - gather(x_cur, graph.dst))
        return dyn, world

    def _context(
        self, target: TargetBatch, latent: Tensor | None, graph: FlatGraph, mesh_rel: Tensor
    ) -> _Graph:
        B, N = target.node_type.shape
        node_type = torch.where(target.node_mask, target.node_type, 0)  # padding: a valid type
        if bool(((node_type < 0) | (node_type >= self.spec.n_node_types)).any()):
            raise ValueError(f"node_type outside [0, {self.spec.n_node_types})")
        edge_type = target.edge_type.reshape(-1)[graph.kept]
        if bool(((edge_type < 0) | (edge_type >= N_EDGE_TYPES)).any()):
            raise ValueError(f"edge_type outside [0, {N_EDGE_TYPES})")
        lin = self.node_encoder.first
        node_static = lin.lookup("type", node_type)  # [B, N, W]
        if self.latent_dim > 0:
            node_static = node_static + lin.project("latent", latent)[:, None]
        node_static = (node_static + lin.bias).reshape(B * N, 1, -1)
        lin = self.edge_encoder.first
        mesh = lin.project("mesh", self.mesh_edge_normalizer(mesh_rel))
        edge_static = (lin.lookup("type", edge_type) + mesh + lin.bias)[:, None]  # [E', 1, W]
        rigid = (target.node_type == RIGID) & target.node_mask
        return _Graph(graph, B, N, node_static, edge_static, rigid if bool(rigid.any()) else None)

    def _process(self, ctx: _Graph, dyn: Tensor, world: Tensor) -> Tensor:
        """Encode, ``n_blocks`` message-passing blocks, decode: normalised velocity [M, K, D]."""
        node_lin, edge_lin = self.node_encoder.first, self.edge_encoder.first
        h = self.node_encoder(node_lin.project("dyn", self.node_normalizer(dyn)) + ctx.node_static)
        e = self.edge_encoder(
            edge_lin.project("world", self.world_edge_normalizer(world)) + ctx.edge_static
        )
        for block in self.blocks:
            h, e = block(h, e, ctx.graph)
        out = self.decoder(h)  # [M, K, D]
        if ctx.rigid is not None:
            out = self._rigid_mean(out, ctx.rigid, ctx.B, ctx.N)
        return out

    @staticmethod
    def _rigid_mean(out: Tensor, rigid: Tensor, B: int, N: int) -> Tensor:
        """Replace the outputs of rigid nodes by their mean over the sample's rigid nodes."""
        M, K, D = out.shape
        o = out.view(B, N, K, D)
        r = rigid[:, :, None, None]
        count = rigid.sum(1).clamp_min(1).to(o.dtype)[:, None, None, None]
        mean = torch.where(r, o, torch.zeros_like(o)).sum(1, keepdim=True) / count  # [B,1,K,D]
        return torch.where(r, mean, o).view(M, K, D)
