"""MangoSimulator: shapes, known nodes, rigid bodies, padding, equivariance, gradients, learning."""

from __future__ import annotations

from dataclasses import replace

import pytest
import torch
import torch.nn.functional as F
from sim_cases import (
    LATENT,
    check_gradients_reach_every_parameter_and_the_latent,
    latent_for,
    make_spec,
    make_target,
)

from peach.data.batch import TargetBatch
from peach.interfaces.simulator import Simulator, masked_rollout_mse
from peach.interfaces.spec import ModelSpec
from peach_plugins.simulators.mango import MangoSimulator
from peach_plugins.simulators.mango.features import SplitLinear
from peach_plugins.simulators.mango.graph_ops import (
    flatten_graph,
    gather_pair_sum,
    scatter_mean,
)
from peach_plugins.simulators.mango.time_embedding import SinusoidalTimeEmbedding
from peach_plugins.simulators.mango.time_patch import TimePatchMerge, unpatch


def make_sim(spec: ModelSpec, latent_dim: int = LATENT, seed: int = 0, **kw) -> MangoSimulator:
    torch.manual_seed(seed)
    kw = {"width": 16, "n_blocks": 2, **kw}
    return MangoSimulator(spec, latent_dim, **kw)


def test_is_a_simulator_and_output_shape():
    spec = make_spec()
    sim = make_sim(spec)
    assert isinstance(sim, Simulator)
    target = make_target(spec)
    pred = sim.rollout(target, latent_for())
    assert pred.shape == target.mesh_pos.shape
    assert torch.isfinite(pred).all()


@pytest.mark.parametrize("has_load,time_patch", [(False, 1), (True, 1), (False, 3)])
def test_known_nodes_and_first_frame(has_load, time_patch):
    spec = make_spec(has_load)
    target = make_target(spec)
    pred = make_sim(spec, time_patch=time_patch).rollout(target, latent_for())
    x0 = target.mesh_pos[:, :1]
    nt = target.node_type
    clamped, collider = nt == 1, nt == 2
    assert clamped.any() and collider.any()
    assert torch.equal(
        pred[:, :, clamped[0]], x0[:, :, clamped[0]].expand_as(pred[:, :, clamped[0]])
    )
    assert torch.equal(pred[:, :, collider[0]], target.mesh_pos[:, :, collider[0]])
    assert torch.equal(pred[:, 0], target.mesh_pos[:, 0])  # frame 0 is x0, predicted nodes too
    free = nt[0] == 0
    assert (pred[:, 1:, free] - x0[:, :, free]).abs().amax() > 0  # and the rest does move


def test_rigid_body_moves_by_one_translation():
    spec = make_spec()
    target = make_target(spec)
    pred = make_sim(spec).rollout(target, latent_for())
    rigid = target.node_type[0] == 3
    disp = pred[:, :, rigid] - target.mesh_pos[:, :1, rigid]  # [B, T, R, D]
    assert disp.abs().amax() > 0
    torch.testing.assert_close(disp, disp[:, :, :1].expand_as(disp), rtol=0, atol=1e-6)
    # the two samples get their own translation
    assert (disp[0, -1, 0] - disp[1, -1, 0]).abs().amax() > 0


@pytest.mark.parametrize("has_load,time_patch", [(False, 1), (True, 1), (True, 3)])
def test_gradients_reach_every_parameter_and_the_latent(has_load, time_patch):
    spec = make_spec(has_load)
    sim = make_sim(spec, time_patch=time_patch)
    check_gradients_reach_every_parameter_and_the_latent(sim, spec)


def pad_target(target: TargetBatch, n_fake_nodes: int = 5, seed: int = 0) -> TargetBatch:
    """Append fake nodes and fake edges (marked False) and interleave the fake edges."""
    g = torch.Generator().manual_seed(seed)
    B, T, N, D = target.mesh_pos.shape
    F_ = n_fake_nodes
    fake_pos = 5 * torch.randn(B, T, F_, D, generator=g)
    fake = torch.arange(N, N + F_)
    real = torch.randint(0, N, (F_,), generator=g)
    extra = torch.cat(
        [
            torch.stack([fake, real]),  # fake -> real
            torch.stack([real, fake]),  # real -> fake
            torch.stack([fake, fake.roll(1)]),  # fake -> fake
            torch.stack([real, real.roll(1)]),  # masked edges between real nodes
        ],
        dim=1,
    )
    E, X = target.edges.shape[2], extra.shape[1]
    edges = torch.cat([target.edges, extra.expand(B, 2, X)], dim=2)
    edge_mask = torch.cat([target.edge_mask, torch.zeros(B, X, dtype=torch.bool)], dim=1)
    edge_type = torch.cat([target.edge_type, torch.randint(0, 2, (B, X), generator=g)], dim=1)
    order = torch.randperm(E + X, generator=g)
    load = target.node_load
    if load is not None:
        load = torch.cat([load, torch.randn(B, T, F_, D, generator=g)], dim=2)
    return replace(
        target,
        mesh_pos=torch.cat([target.mesh_pos, fake_pos], dim=2),
        node_type=torch.cat([target.node_type, torch.randint(0, 4, (B, F_), generator=g)], dim=1),
        node_mask=torch.cat([target.node_mask, torch.zeros(B, F_, dtype=torch.bool)], dim=1),
        edges=edges[:, :, order],
        edge_mask=edge_mask[:, order],
        edge_type=edge_type[:, order],
        node_load=load,
    )


@pytest.mark.parametrize("has_load,time_patch", [(False, 1), (True, 1), (True, 3)])
def test_padding_does_not_change_real_nodes(has_load, time_patch):
    spec = make_spec(has_load)
    sim = make_sim(spec, time_patch=time_patch)
    target = make_target(spec)
    latent = latent_for()
    ref = sim.rollout(target, latent)
    padded = pad_target(target)
    out = sim.rollout(padded, latent)
    N = target.mesh_pos.shape[2]
    torch.testing.assert_close(out[:, :, :N], ref, rtol=1e-5, atol=1e-6)
    # the loss ignores padding too
    torch.testing.assert_close(
        sim.training_loss(padded, latent), sim.training_loss(target, latent), rtol=1e-5, atol=1e-8
    )


def test_samples_do_not_interact():
    spec = make_spec()
    sim = make_sim(spec)
    target = make_target(spec)
    latent = latent_for()
    both = sim.rollout(target, latent)
    first = replace(
        target,
        **{
            k: getattr(target, k)[:1]
            for k in ("mesh_pos", "node_type", "node_mask", "edges", "edge_mask", "edge_type")
        },
    )
    torch.testing.assert_close(sim.rollout(first, latent[:1]), both[:1], rtol=1e-5, atol=1e-6)


def test_permutation_equivariance():
    spec = make_spec(has_load=True)
    sim = make_sim(spec)
    target = make_target(spec)
    latent = latent_for()
    ref = sim.rollout(target, latent)
    g = torch.Generator().manual_seed(5)
    N, E = target.mesh_pos.shape[2], target.edges.shape[2]
    perm = torch.randperm(N, generator=g)  # new node i is old node perm[i]
    inv = torch.empty_like(perm)
    inv[perm] = torch.arange(N)
    eperm = torch.randperm(E, generator=g)
    permuted = replace(
        target,
        mesh_pos=target.mesh_pos[:, :, perm],
        node_type=target.node_type[:, perm],
        node_mask=target.node_mask[:, perm],
        edges=inv[target.edges][:, :, eperm],
        edge_mask=target.edge_mask[:, eperm],
        edge_type=target.edge_type[:, eperm],
        node_load=target.node_load[:, :, perm],
    )
    out = sim.rollout(permuted, latent)
    torch.testing.assert_close(out, ref[:, :, perm], rtol=1e-5, atol=1e-6)


def test_no_context_latent_dim_zero():
    spec = make_spec()
    sim = make_sim(spec, latent_dim=0)
    target = make_target(spec)
    assert sim.rollout(target, None).shape == target.mesh_pos.shape
    with pytest.raises(ValueError):
        make_sim(spec).rollout(target, None)


def test_checkpointed_blocks_match():
    spec = make_spec()
    target = make_target(spec)
    latent = latent_for()
    grads = []
    for ckpt in (False, True):
        sim = make_sim(spec, checkpoint_blocks=ckpt)
        loss = sim.training_loss(target, latent)
        loss.backward()
        grads.append((loss.detach(), [p.grad.clone() for p in sim.parameters()]))
    torch.testing.assert_close(grads[0][0], grads[1][0])
    for a, b in zip(grads[0][1], grads[1][1], strict=True):
        torch.testing.assert_close(a, b, rtol=1e-4, atol=1e-7)


def test_bfloat16_autocast_runs():
    spec = make_spec()
    target = make_target(spec)
    sim = make_sim(spec)
    latent = latent_for()
    with torch.autocast("cpu", dtype=torch.bfloat16):
        loss = sim.training_loss(target, latent)
    loss.backward()
    assert torch.isfinite(loss)


def test_graph_ops_match_dense_reference():
    g = torch.Generator().manual_seed(0)
    B, N, E, T, Fd = 2, 6, 14, 3, 4
    edges = torch.randint(0, N, (B, 2, E), generator=g)
    edge_mask = torch.rand(B, E, generator=g) < 0.7
    node_mask = torch.ones(B, N, dtype=torch.bool)
    node_mask[1, -2:] = False
    graph = flatten_graph(edges, edge_mask, node_mask)
    x = torch.randn(B * N, T, Fd, generator=g)
    y = torch.randn(B * N, T, Fd, generator=g)
    # reference: loop over the kept edges
    src_ref, dst_ref = [], []
    for b in range(B):
        for k in range(E):
            s, d = edges[b, :, k].tolist()
            if edge_mask[b, k] and node_mask[b, s] and node_mask[b, d]:
                src_ref.append(b * N + s)
                dst_ref.append(b * N + d)
    assert graph.src.tolist() == src_ref and graph.dst.tolist() == dst_ref
    pair = gather_pair_sum(x, y, graph)
    torch.testing.assert_close(pair, x[graph.src] + y[graph.dst])
    vals = torch.randn(graph.num_edges, T, Fd, generator=g)
    mean = scatter_mean(vals, graph.dst, B * N, inv_count=graph.inv_in_degree)
    for m in range(B * N):
        sel = graph.dst == m
        want = vals[sel].mean(0) if sel.any() else torch.zeros(T, Fd)
        torch.testing.assert_close(mean[m], want)
    # the masked form, on the unfiltered edges of sample 0
    mask = edge_mask[0]
    masked = scatter_mean(torch.ones(E, T, Fd), edges[0, 1], N, mask=mask)
    has = torch.zeros(N, dtype=torch.bool)
    has[edges[0, 1][mask]] = True
    torch.testing.assert_close(masked, has[:, None, None].float().expand(N, T, Fd))


@pytest.mark.parametrize("mlp_layers", [1, 2])
def test_message_passing_block_is_the_concatenated_update(mlp_layers):
    """The split first Linear and the in-place residuals compute MaNGO's update as written:
    e' = LN(MLP([e, h_src, h_dst])) + e, h' = LN(MLP([h, mean_in e'])) + h, where one layer
    is Linear + activation (the public code without hidden layers)."""
    from peach_plugins.simulators.mango.blocks import MessagePassingBlock

    torch.manual_seed(0)
    W, T = 8, 3
    block = MessagePassingBlock(W, mlp_layers, "leaky_relu")
    edges = torch.tensor([[[0, 1, 2, 3, 1], [1, 2, 3, 0, 3]]])
    graph = flatten_graph(
        edges, torch.ones(1, 5, dtype=torch.bool), torch.ones(1, 4, dtype=torch.bool)
    )
    h, e = torch.randn(4, T, W), torch.randn(5, T, W)

    def mlp(first, tail, x):
        y = first(x)
        if mlp_layers == 1:
            return F.leaky_relu(y)
        return tail[1](F.leaky_relu(y))

    e_want = (
        block.edge_norm(
            mlp(block.edge_in, block.edge_tail, torch.cat([e, h[graph.src], h[graph.dst]], -1))
        )
        + e
    )
    agg = torch.stack([e_want[graph.dst == m].mean(0) for m in range(4)])
    h_want = block.node_norm(mlp(block.node_in, block.node_tail, torch.cat([h, agg], -1))) + h
    h_got, e_got = block(h, e, graph)
    torch.testing.assert_close(e_got, e_want)
    torch.testing.assert_close(h_got, h_want)
    n_linear = sum(isinstance(m, torch.nn.Linear) for m in block.modules())
    assert n_linear == 2 * mlp_layers


def test_split_linear_is_one_linear():
    torch.manual_seed(0)
    lin = SplitLinear({"a": 3, "b": 0, "c": 5}, 7)
    a, c = torch.randn(4, 3), torch.randn(4, 5)
    want = lin(torch.cat([a, c], dim=-1))
    got = lin.project("a", a) + lin.project("c", c) + lin.bias
    torch.testing.assert_close(got, want)
    idx = torch.tensor([0, 2, 1, 2])
    onehot = torch.nn.functional.one_hot(idx, 3).float()
    torch.testing.assert_close(lin.lookup("a", idx), lin.project("a", onehot))


def test_time_embedding():
    emb = SinusoidalTimeEmbedding(32, n_frames=52)(torch.linspace(0, 1, 52))
    assert emb.shape == (52, 32)
    assert emb.abs().max() <= 1.0
    assert torch.linalg.matrix_rank(emb) > 16  # frames are well separated


def test_time_patch_merge_and_unpatch():
    """Latent frame k sees input frames k*p .. k*p+p-1 only; unpatch undoes the frame grouping."""
    torch.manual_seed(0)
    merge = TimePatchMerge(width=4, patch=3)
    x = torch.randn(5, 8, 4, requires_grad=True)  # T = 8: the last patch is padded by 1 frame
    y = merge(x)
    assert y.shape == (5, 3, 4)
    y[:, 1].sum().backward()
    touched = x.grad.abs().sum((0, 2)) > 0
    assert touched.tolist() == [False, False, False, True, True, True, False, False]
    frames = torch.arange(9.0).view(1, 9, 1).expand(2, 9, 2)  # [R, T, D], frame t holds t
    patched = frames.reshape(2, 3, 6)  # [R, T / p, p * D]
    torch.testing.assert_close(unpatch(patched, 8, 3), frames[:, :8])
    identity = TimePatchMerge(width=4, patch=1)
    assert identity(x) is x and not list(identity.parameters())
    assert merge(torch.zeros(0, 8, 4)).shape == (0, 3, 4)  # no edges at all
    with pytest.raises(ValueError, match="time_patch"):
        TimePatchMerge(width=4, patch=0)


@pytest.mark.parametrize("patch", [1, 3, 4])
def test_merge_linear_is_the_merge_of_the_linear(patch):
    """The folded map equals merging the encoded frames, in value and in every gradient."""
    torch.manual_seed(0)
    merge = TimePatchMerge(width=6, patch=patch)
    x = torch.randn(5, 10, 3, requires_grad=True)  # T = 10: p = 3 and 4 pad the last patch
    weight = torch.randn(6, 3, requires_grad=True)
    frame = torch.randn(10, 6, requires_grad=True)
    static = torch.randn(5, 6, requires_grad=True)
    leaves = [x, weight, frame, static, *merge.parameters()]
    ref = merge(F.linear(x, weight) + frame + static[:, None])
    out = merge.merge_linear(x, weight, frame, static)
    torch.testing.assert_close(out, ref)
    g = torch.randn_like(ref)
    grads = torch.autograd.grad(ref, leaves, g), torch.autograd.grad(out, leaves, g)
    for a, b in zip(*grads, strict=True):
        torch.testing.assert_close(b, a)
    empty = merge.merge_linear(torch.zeros(0, 10, 3), weight, frame, torch.zeros(0, 6))
    assert empty.shape == (0, -(-10 // patch), 6)


@pytest.mark.parametrize("has_load", [False, True])
def test_encoders_fold_the_time_patch(has_load):
    """The simulator's encoders with the merge folded in match encode-then-merge."""
    from peach_plugins.simulators.mango import features

    spec = make_spec(has_load=has_load)
    sim = make_sim(spec, time_patch=3)
    target = make_target(spec)
    folded = sim.rollout(target, latent_for())

    def unfolded(cls):  # encode every frame, then merge
        plain = cls.forward
        return lambda self, *args, patch, **kw: patch(plain(self, *args, **kw))

    with pytest.MonkeyPatch.context() as mp:
        for cls in (features.NodeEncoder, features.EdgeEncoder):
            mp.setattr(cls, "forward", unfolded(cls))
        reference = sim.rollout(target, latent_for())
    torch.testing.assert_close(folded, reference)


def test_time_patch_one_keeps_the_plain_layout():
    """p = 1 adds no parameters, so checkpoints from before the option still load."""
    spec = make_spec()
    plain = make_sim(spec, time_patch=1).state_dict()
    assert not [k for k in plain if "patch" in k]
    assert plain["decoder.tail.1.weight"].shape == (spec.dim, 16)  # one frame per latent frame
    patched = make_sim(spec, time_patch=2).state_dict()
    assert patched["decoder.tail.1.weight"].shape == (2 * spec.dim, 16)
    assert set(patched) - set(plain) == {
        "node_patch.mix.weight",
        "node_patch.mix.bias",
        "edge_patch.mix.weight",
        "edge_patch.mix.bias",
    }


@pytest.mark.parametrize("time_patch", [1, 2])
def test_overfits_one_batch(time_patch):
    """100 Adam steps fit a target the architecture can express far better than 'stay at x0'.

    Free nodes drift by a per-sample velocity read from the latent plus a term from the local
    geometry (mean neighbour offset at t=0); clamped and collider nodes as usual.
    """
    spec = make_spec()
    target = make_target(spec, seed=1)
    target = replace(target, node_type=torch.where(target.node_type == 3, 0, target.node_type))
    latent = latent_for(seed=1)
    x0 = target.mesh_pos[:, :1]
    src, dst = target.edges[0]
    N = x0.shape[2]
    nbr_mean = torch.zeros_like(x0[:, 0]).index_add_(1, dst, x0[:, 0][:, src])
    nbr_mean = nbr_mean / torch.bincount(dst, minlength=N)[None, :, None]
    velocity = 0.5 * latent[:, None, None, :2] + 0.5 * (nbr_mean - x0[:, 0])[:, None]
    pos = x0 + target.time[None, :, None, None] * velocity
    nt = target.node_type[:, None, :, None]
    pos = torch.where(nt == 2, target.mesh_pos, torch.where(nt == 1, x0.expand_as(pos), pos))
    target = replace(target, mesh_pos=pos)
    stay = masked_rollout_mse(x0.expand_as(pos), target).item()

    sim = make_sim(spec, width=32, n_blocks=2, time_patch=time_patch)
    opt = torch.optim.Adam(sim.parameters(), lr=3e-3)
    losses = []
    for _ in range(100):
        opt.zero_grad()
        loss = sim.training_loss(target, latent)
        loss.backward()
        opt.step()
        losses.append(loss.item())
    assert losses[-1] < losses[0] / 50
    assert losses[-1] < stay / 50


def test_output_scale_scales_the_displacement():
    """The decoded displacement is multiplied by output_scale (None: spec.disp_scale)."""
    target = make_target(make_spec())
    latent = latent_for()
    x0 = target.mesh_pos[:, :1]
    free = (target.node_type == 0)[:, None, :, None] & target.node_mask[:, None, :, None]
    disp = {}
    for scale in (1.0, 0.25):
        spec = replace(make_spec(), disp_scale=scale)
        with torch.no_grad():
            disp[scale] = (make_sim(spec, output_scale=None).rollout(target, latent) - x0) * free
    torch.testing.assert_close(disp[0.25], 0.25 * disp[1.0])
    assert disp[1.0].abs().max() > 0
    assert make_sim(replace(make_spec(), disp_scale=0.25)).output_scale == 1.0  # the default
    assert make_sim(make_spec(), output_scale=0.25).output_scale == 0.25
    with pytest.raises(ValueError, match="output_scale"):
        make_sim(make_spec(), output_scale=0.0)


def test_normalize_inputs_accumulates_in_training_then_freezes():
    """normalize_inputs: statistics from training-mode rollouts only, saved in the state_dict."""
    spec = make_spec(has_load=True)
    target, latent = make_target(spec), latent_for()
    sim = make_sim(spec, normalize_inputs=True, normalizer_steps=2)
    assert int(sim.dyn_normalizer.count) == 0
    sim.eval()
    with torch.no_grad():
        sim.rollout(target, latent)
    assert int(sim.dyn_normalizer.count) == 0  # evaluation never updates the statistics
    sim.train()
    for _ in range(3):
        sim.training_loss(target, latent).backward()
    assert int(sim.dyn_normalizer.steps) == 2 and int(sim.edge_normalizer.steps) == 2
    # standardised collider velocities are O(1) where the raw ones are small
    assert (sim.dyn_normalizer.std[: spec.dim] > 0).all()
    assert torch.isfinite(sim.edge_normalizer.mean).all()
    clone = make_sim(spec, seed=1, normalize_inputs=True, normalizer_steps=2)
    clone.load_state_dict(sim.state_dict())
    sim.eval(), clone.eval()
    with torch.no_grad():
        torch.testing.assert_close(clone.rollout(target, latent), sim.rollout(target, latent))
    assert not hasattr(make_sim(spec), "dyn_normalizer")  # off by default: old checkpoints load


def test_zero_latent_init_starts_unconditioned_and_learns_the_latent():
    spec = make_spec()
    sim = make_sim(spec, latent_init="zero")
    target = make_target(spec)
    latent = latent_for()
    # every latent gives the same rollout at initialisation
    torch.testing.assert_close(sim.rollout(target, latent), sim.rollout(target, 5 * latent + 1))
    sim.training_loss(target, latent).backward()
    grad = sim.node_encoder.linear.linear.weight.grad[:, sim.node_encoder.linear.slices["latent"]]
    assert grad.abs().sum() > 0  # the zero weights still get a gradient
    default = make_sim(spec)
    assert not torch.allclose(
        default.rollout(target, latent), default.rollout(target, 5 * latent + 1)
    )
    with pytest.raises(ValueError, match="latent_init"):
        make_sim(spec, latent_init="small")
