"""``MangoSimulator``: predicts a whole mesh trajectory in one forward pass (MaNGO).

One static graph for the whole trajectory.  The input trajectory is x0 repeated over T for
the deformable nodes, the known path for scripted colliders (type 2) and x0 for clamped nodes
(type 1).  Node and edge features of every frame are encoded by one Linear each, refined by
``n_blocks`` layers of (temporal conv per node, message passing per frame), and decoded to a
displacement from x0 for every frame at once.

Internal layout: nodes are flattened over the batch (M = B * N) and kept node-major,
[M, T, W]; edges are the real edges only, [E', T, W].  Padded nodes and edges are dropped or
ignored, so they never change the prediction of real nodes.
"""

from __future__ import annotations

import torch
import torch.nn.functional as F
from torch import Tensor, nn
from torch.utils.checkpoint import checkpoint

from peach.data.batch import TargetBatch
from peach.interfaces.simulator import Simulator
from peach.interfaces.spec import ModelSpec
from peach_plugins.nn.normalizer import OnlineNormalizer
from peach_plugins.simulators.mango.blocks import MLP, MangoBlock
from peach_plugins.simulators.mango.features import EdgeEncoder, NodeEncoder
from peach_plugins.simulators.mango.graph_ops import flatten_graph
from peach_plugins.simulators.mango.time_embedding import SinusoidalTimeEmbedding
from peach_plugins.simulators.mango.time_patch import TimePatchMerge, unpatch

RIGID = 3  # node type of rigid-body nodes (e.g. the trampoline ball)


class MangoSimulator(Simulator):
    """Trajectory-level graph network simulator conditioned on a task latent.

    ``mlp_layers`` counts the Linear layers of the edge and node MLPs of every block (hidden
    width ``width``; 1 is one Linear and the activation, the public MaNGO code's default), each
    followed by a LayerNorm and a residual; ``decoder_layers`` those of the output MLP (2, as
    MaNGO's: Linear, act, Linear).  ``checkpoint_blocks`` recomputes
    each block in the backward pass (less memory, about one more forward of compute).
    ``normalize_inputs`` standardises velocities, loads and edge geometry with online
    normalisers fitted on the first ``normalizer_steps`` training rollouts (buffers, saved
    with the weights).  ``time_patch`` (p) lets the blocks carry ceil(T / p) latent frames,
    each mixing p input frames and decoding p output frames (``time_patch.py``): about p times
    less compute in the blocks, for scenes whose motion is smooth over p frames.
    ``latent_init="zero"`` starts the latent's input weights at zero, so that at
    initialisation the conditioned simulator is the unconditioned one and the latent's
    influence grows from the gradient (as a zero-initialised conditioning path); "default"
    draws them with the rest of the input layer.
    """

    def __init__(
        self,
        spec: ModelSpec,
        latent_dim: int,
        width: int = 128,
        n_blocks: int = 15,
        mlp_layers: int = 2,
        decoder_layers: int = 2,
        kernel_size: int = 7,
        time_dim: int = 32,
        activation: str = "leaky_relu",
        checkpoint_blocks: bool = False,
        output_scale: float | None = 1.0,
        normalize_inputs: bool = False,
        normalizer_steps: int = 1000,
        time_patch: int = 1,
        latent_init: str = "default",
    ) -> None:
        super().__init__(spec, latent_dim)
        if latent_init not in ("default", "zero"):
            raise ValueError(f"latent_init must be 'default' or 'zero', got {latent_init!r}")
        output_scale = spec.disp_scale if output_scale is None else output_scale
        if not output_scale > 0:
            raise ValueError(f"output_scale must be > 0, got {output_scale}")
        self.width = width
        self.output_scale = float(output_scale)
        self.checkpoint_blocks = checkpoint_blocks
        self.time_embedding = SinusoidalTimeEmbedding(time_dim, spec.n_frames)
        self.node_encoder = NodeEncoder(
            spec.n_node_types, latent_dim, spec.dim, spec.has_load, time_dim, width
        )
        if latent_init == "zero" and latent_dim > 0:
            with torch.no_grad():
                self.node_encoder.linear.weight("latent").zero_()
        self.edge_encoder = EdgeEncoder(spec.dim, time_dim, width)
        self.time_patch = int(time_patch)
        self.node_patch = TimePatchMerge(width, self.time_patch)
        self.edge_patch = TimePatchMerge(width, self.time_patch)
        self.blocks = nn.ModuleList(
            MangoBlock(width, kernel_size, mlp_layers, activation) for _ in range(n_blocks)
        )
        self.decoder = MLP(width, width, spec.dim * self.time_patch, decoder_layers, activation)
        self.normalize_inputs = normalize_inputs
        if normalize_inputs:
            n_dyn = spec.dim * (2 if spec.has_load else 1)
            self.dyn_normalizer = OnlineNormalizer(n_dyn, normalizer_steps)
            self.edge_normalizer = OnlineNormalizer(spec.dim + 1, normalizer_steps)

    def rollout(self, target: TargetBatch, latent: Tensor | None) -> Tensor:
        pos = target.mesh_pos
        B, T, N, D = pos.shape
        if D != self.spec.dim:
            raise ValueError(f"mesh_pos has dimension {D}, the spec says {self.spec.dim}")
        if self.latent_dim > 0:
            if latent is None or latent.shape != (B, self.latent_dim):
                got = None if latent is None else tuple(latent.shape)
                raise ValueError(f"expected a latent of shape {(B, self.latent_dim)}, got {got}")
            latent = latent.to(pos.dtype)
        else:
            latent = None

        x0 = pos[:, :1]  # [B, 1, N, D]
        traj = self.impose_known(x0.expand(B, T, N, D), target)  # input trajectory
        traj = traj.transpose(1, 2).reshape(B * N, T, D)  # [M, T, D]
        velocity = F.pad(traj[:, 1:] - traj[:, :-1], (0, 0, 1, 0))  # zero at t = 0
        load = None
        if self.spec.has_load:
            if target.node_load is None:
                raise ValueError("the spec has_load but target.node_load is None")
            load = target.node_load.to(pos.dtype).transpose(1, 2).reshape(B * N, T, D)

        graph = flatten_graph(target.edges, target.edge_mask, target.node_mask)
        edge_type = target.edge_type.reshape(-1)[graph.kept]
        temb = self.time_embedding(target.time).to(pos.dtype)  # [T, time_dim]

        node_type = torch.where(target.node_mask, target.node_type, 0)  # padding: any valid type
        # input statistics come from training rollouts only (MeshGraphNets' online normalisers)
        fit = self.normalize_inputs and self.training and torch.is_grad_enabled()
        edge_normalizer = None
        if self.normalize_inputs:
            velocity, load = self._normalize_dyn(velocity, load, target.node_mask, fit)
            edge_normalizer = self.edge_normalizer
        # the encoders fold in the time-patch merge (time_patch.py): [M, T', W], [E', T', W]
        h = self.node_encoder(node_type, latent, velocity, load, temb, patch=self.node_patch)
        e = self.edge_encoder(
            traj, edge_type, graph, temb, edge_normalizer, fit, patch=self.edge_patch
        )
        use_ckpt = self.checkpoint_blocks and torch.is_grad_enabled()
        for block in self.blocks:
            if use_ckpt:
                h, e = checkpoint(block, h, e, graph, use_reentrant=False)
            else:
                h, e = block(h, e, graph)

        disp = unpatch(self.decoder(h), T, self.time_patch)  # [M, T, D]
        disp = disp.reshape(B, N, T, D).transpose(1, 2) * self.output_scale  # [B, T, N, D]
        disp = self.constrain_displacement(disp, target)
        return self.impose_known(x0 + disp, target)

    def _normalize_dyn(
        self,
        velocity: Tensor,  # [M, T, D]
        load: Tensor | None,  # [M, T, D]
        node_mask: Tensor,  # [B, N]
        fit: bool,
    ) -> tuple[Tensor, Tensor | None]:
        """Standardised velocity (and load), statistics over real nodes when ``fit``.

        Raw velocities are ~1e-2 of the other inputs in normalised coordinates, so without
        this the input Linear barely sees the collider's motion at initialisation.
        """
        dyn = velocity if load is None else torch.cat([velocity, load], dim=-1)
        if fit:
            self.dyn_normalizer.update(dyn, node_mask.reshape(-1, 1).expand(-1, dyn.shape[1]))
        dyn = self.dyn_normalizer(dyn)
        D = self.spec.dim
        return (dyn, None) if load is None else (dyn[..., :D], dyn[..., D:])

    @staticmethod
    def constrain_displacement(disp: Tensor, target: TargetBatch) -> Tensor:
        """Zero at t=0 and on padded nodes; rigid nodes (type 3) share one translation per sample.

        Replacing every rigid node's displacement by the mean over the sample's rigid nodes is
        the same as replacing its per-step increments by their mean (the mean is linear and the
        displacement starts at zero), i.e. a translation-only rigid motion.
        """
        keep = torch.ones_like(disp[:1, :, :1, :1])
        keep[:, 0] = 0
        disp = disp * keep * target.node_mask[:, None, :, None].to(disp.dtype)
        rigid = (target.node_type == RIGID) & target.node_mask  # [B, N]
        if bool(rigid.any()):
            r = rigid[:, None, :, None]  # [B, 1, N, 1]
            count = rigid.sum(1).clamp_min(1).to(disp.dtype)[:, None, None, None]
            mean = (disp * r.to(disp.dtype)).sum(2, keepdim=True) / count  # [B, T, 1, D]
            disp = torch.where(r, mean, disp)
        return disp
