"""MgnSimulator (step-based MeshGraphNets): shapes, known nodes, rigid bodies, padding,
normalisers, save/load, gradients and a small overfit."""

from __future__ import annotations

import io
from dataclasses import replace

import pytest
import torch
from sim_cases import (
    LATENT,
    check_gradients_reach_every_parameter_and_the_latent,
    latent_for,
    make_spec,
    make_target,
)

from peach.data.batch import TargetBatch
from peach.data.random_batch import random_task_batch
from peach.interfaces.simulator import Simulator, masked_rollout_mse
from peach.interfaces.spec import ModelSpec
from peach_plugins.nn.normalizer import OnlineNormalizer
from peach_plugins.simulators.mgn import MgnSimulator


def make_sim(spec: ModelSpec, latent_dim: int = LATENT, seed: int = 0, **kw) -> MgnSimulator:
    torch.manual_seed(seed)
    kw = {"width": 16, "n_blocks": 2, **kw}
    return MgnSimulator(spec, latent_dim, **kw)


def warm_up(sim: MgnSimulator, target: TargetBatch, latent, steps: int = 3) -> None:
    """A few training-mode loss evaluations, so that the normalisers hold real statistics."""
    sim.train()
    for _ in range(steps):
        sim.training_loss(target, latent)


def pad(target: TargetBatch, n_extra: int = 4, seed: int = 0) -> TargetBatch:
    """Append padded nodes (far away, random types and loads) and padded edges.

    Padded edges join padded and real nodes in both directions, padded nodes among themselves,
    and real nodes among themselves (masked out); the edge order is shuffled.
    """
    g = torch.Generator().manual_seed(seed)
    B, T, N, D = target.mesh_pos.shape
    new = torch.arange(N, N + n_extra)
    old = torch.randint(0, N, (n_extra,), generator=g)
    extra = torch.cat(
        [
            torch.stack([new, old]),
            torch.stack([old, new]),
            torch.stack([new, new.roll(1)]),
            torch.stack([old, old.roll(1)]),
        ],
        dim=1,
    )
    E, X = target.edges.shape[2], extra.shape[1]
    perm = torch.randperm(E + X, generator=g)
    edges = torch.cat([target.edges, extra.expand(B, 2, X)], dim=2)[:, :, perm]
    edge_mask = torch.cat([target.edge_mask, torch.zeros(B, X, dtype=torch.bool)], 1)[:, perm]
    edge_type = torch.cat([target.edge_type, torch.randint(0, 2, (B, X), generator=g)], 1)
    load = target.node_load
    if load is not None:
        load = torch.cat([load, 9 * torch.randn(B, T, n_extra, D, generator=g)], dim=2)
    return replace(
        target,
        mesh_pos=torch.cat([target.mesh_pos, 7 * torch.randn(B, T, n_extra, D, generator=g)], 2),
        node_type=torch.cat([target.node_type, torch.randint(0, 4, (B, n_extra), generator=g)], 1),
        node_mask=torch.cat([target.node_mask, torch.zeros(B, n_extra, dtype=torch.bool)], 1),
        edges=edges,
        edge_mask=edge_mask,
        edge_type=edge_type[:, perm],
        node_load=load,
    )


def state_roundtrip(sim: MgnSimulator, rebuild) -> MgnSimulator:
    buf = io.BytesIO()
    torch.save(sim.state_dict(), buf)
    buf.seek(0)
    fresh = rebuild()
    fresh.load_state_dict(torch.load(buf, weights_only=True))
    return fresh


# ---- the generic plugin checks of tests/test_plugins.py, before the entry point exists -------
@pytest.mark.parametrize("latent_dim", [0, 16])
def test_generic_plugin_contract(latent_dim):
    spec = ModelSpec(dim=2, n_params=2, n_frames=8, n_observed=4, n_points=32, latent_dim=16)
    batch = random_task_batch(spec, batch_size=2, n_context=2)
    sim = MgnSimulator(spec, latent_dim=latent_dim)  # paper size
    assert isinstance(sim, Simulator)
    latent = torch.randn(2, latent_dim, requires_grad=True) if latent_dim else None
    pred = sim.rollout(batch.target, latent)
    assert pred.shape == batch.target.mesh_pos.shape
    sim.training_loss(batch.target, latent).backward()
    assert all(p.grad is not None for p in sim.parameters())
    if latent is not None:
        assert latent.grad.abs().sum() > 0
    lat = None if latent is None else latent.detach()
    fresh = state_roundtrip(sim, lambda: MgnSimulator(spec, latent_dim=latent_dim))
    sim.eval()
    fresh.eval()
    torch.testing.assert_close(fresh.rollout(batch.target, lat), sim.rollout(batch.target, lat))


# ---- rollout -------------------------------------------------------------------------------
@pytest.mark.parametrize("has_load", [False, True])
def test_rollout_shape_known_nodes_and_first_frame(has_load):
    spec = make_spec(has_load)
    target = make_target(spec)
    sim = make_sim(spec)
    warm_up(sim, target, latent_for())
    sim.eval()
    pred = sim.rollout(target, latent_for())
    assert pred.shape == target.mesh_pos.shape
    assert torch.isfinite(pred).all()
    x0 = target.mesh_pos[:, :1]
    nt = target.node_type[0]
    clamped, collider, free = nt == 1, nt == 2, nt == 0
    assert clamped.any() and collider.any()
    assert torch.equal(pred[:, :, clamped], x0[:, :, clamped].expand_as(pred[:, :, clamped]))
    assert torch.equal(pred[:, :, collider], target.mesh_pos[:, :, collider])
    assert torch.equal(pred[:, 0], target.mesh_pos[:, 0])
    assert (pred[:, 1:, free] - x0[:, :, free]).abs().amax() > 0  # the rest moves


def test_rigid_body_moves_by_one_translation_per_step():
    spec = make_spec()
    target = make_target(spec)
    latent = latent_for()
    sim = make_sim(spec)
    warm_up(sim, target, latent)
    pred = sim.rollout(target, latent)
    rigid = target.node_type[0] == 3
    step = pred[:, 1:, rigid] - pred[:, :-1, rigid]  # [B, T-1, R, D]
    assert step.abs().amax() > 0
    torch.testing.assert_close(step, step[:, :, :1].expand_as(step), rtol=0, atol=1e-6)
    assert (step[0, :, 0] - step[1, :, 0]).abs().amax() > 0  # each sample its own motion
    # the one-step model used by training_loss applies the same constraint
    x = target.mesh_pos[:, 2:5] + 0.01 * torch.randn(2, 3, 20, 2)
    vel = sim.predict_velocity(target, latent, x, target.mesh_pos[:, 1:4])
    assert vel.shape == x.shape
    torch.testing.assert_close(
        vel[:, :, rigid], vel[:, :, rigid][:, :, :1].expand_as(vel[:, :, rigid])
    )


def test_rollout_matches_the_one_step_model():
    spec = make_spec(has_load=True)
    target = make_target(spec)
    latent = latent_for()
    sim = make_sim(spec)
    warm_up(sim, target, latent)
    sim.eval()
    pred = sim.rollout(target, latent)
    free = target.node_type[0] == 0
    for t in (0, 3):
        cur, prev = pred[:, t, None], pred[:, max(t - 1, 0), None]  # zero velocity at t = 0
        vel = sim.predict_velocity(target, latent, cur, prev, target.node_load[:, t, None])
        want = (pred[:, t] + vel[:, 0])[:, free]
        torch.testing.assert_close(pred[:, t + 1, free], want, rtol=1e-5, atol=1e-6)


@pytest.mark.parametrize("has_load", [False, True])
def test_padding_does_not_change_real_nodes(has_load):
    spec = make_spec(has_load)
    target = make_target(spec)
    latent = latent_for()
    padded = pad(target)
    N = target.mesh_pos.shape[2]
    # training: same frames (same seed), no noise -> same loss and same normaliser statistics
    sims = [make_sim(spec, noise_std=0.0), make_sim(spec, noise_std=0.0)]
    losses = []
    for sim, tgt in zip(sims, (target, padded), strict=True):
        torch.manual_seed(3)
        losses.append(sim.training_loss(tgt, latent))
    torch.testing.assert_close(losses[1], losses[0], rtol=1e-5, atol=1e-8)
    for (k, a), b in zip(sims[0].state_dict().items(), sims[1].state_dict().values(), strict=True):
        torch.testing.assert_close(b, a, rtol=1e-5, atol=1e-7, msg=k)
    ref = sims[0].rollout(target, latent)
    out = sims[0].rollout(padded, latent)
    torch.testing.assert_close(out[:, :, :N], ref, rtol=1e-5, atol=1e-6)
    assert torch.isfinite(out).all()


def test_non_finite_padding_is_harmless():
    spec = make_spec(has_load=True)
    target = make_target(spec)
    padded = pad(target)
    fake = ~padded.node_mask[:, None, :, None]
    nan = torch.full_like(padded.mesh_pos, float("nan"))
    padded = replace(
        padded,
        mesh_pos=torch.where(fake, nan, padded.mesh_pos),
        node_load=torch.where(fake, nan, padded.node_load),
    )
    sim = make_sim(spec)
    latent = latent_for().requires_grad_(True)
    loss = sim.training_loss(padded, latent)
    loss.backward()
    assert torch.isfinite(loss) and torch.isfinite(latent.grad).all()
    assert all(torch.isfinite(p.grad).all() for p in sim.parameters())
    assert all(torch.isfinite(b).all() for b in sim.buffers())
    N = target.mesh_pos.shape[2]
    assert torch.isfinite(sim.rollout(padded, latent)[:, :, :N]).all()


def test_samples_do_not_interact():
    spec = make_spec()
    target = make_target(spec)
    latent = latent_for()
    sim = make_sim(spec)
    warm_up(sim, target, latent)
    both = sim.rollout(target, latent)
    keys = ("mesh_pos", "node_type", "node_mask", "edges", "edge_mask", "edge_type")
    first = replace(target, **{k: getattr(target, k)[:1] for k in keys})
    torch.testing.assert_close(sim.rollout(first, latent[:1]), both[:1], rtol=1e-5, atol=1e-6)


def test_translation_invariance():
    spec = make_spec()
    target = make_target(spec)
    latent = latent_for()
    sim = make_sim(spec)
    warm_up(sim, target, latent)
    shift = torch.tensor([0.7, -0.3])
    ref = sim.rollout(target, latent)
    out = sim.rollout(replace(target, mesh_pos=target.mesh_pos + shift), latent)
    torch.testing.assert_close(out - shift, ref, rtol=1e-5, atol=1e-5)


def test_latent_checks():
    spec = make_spec()
    target = make_target(spec)
    assert make_sim(spec, latent_dim=0).rollout(target, None).shape == target.mesh_pos.shape
    with pytest.raises(ValueError):
        make_sim(spec).rollout(target, None)
    with pytest.raises(ValueError):
        make_sim(spec).training_loss(target, torch.zeros(2, LATENT + 1))


# ---- training objective -------------------------------------------------------------------
@pytest.mark.parametrize("has_load", [False, True])
def test_gradients_reach_every_parameter_and_the_latent(has_load):
    spec = make_spec(has_load)
    check_gradients_reach_every_parameter_and_the_latent(make_sim(spec), spec)


def test_noise_and_frame_sampling_are_random_but_seeded():
    spec = make_spec()
    target = make_target(spec)
    sim = make_sim(spec)
    sim.eval()  # normalisers fixed
    torch.manual_seed(1)
    a = sim.training_loss(target, latent_for())
    torch.manual_seed(1)
    b = sim.training_loss(target, latent_for())
    c = sim.training_loss(target, latent_for())
    assert torch.equal(a, b) and not torch.equal(a, c)


def test_bfloat16_autocast_runs():
    spec = make_spec()
    target = make_target(spec)
    sim = make_sim(spec)
    with torch.autocast("cpu", dtype=torch.bfloat16):
        loss = sim.training_loss(target, latent_for())
        pred = sim.rollout(target, latent_for())
    loss.backward()
    assert torch.isfinite(loss) and torch.isfinite(pred).all()


# ---- normalisers ----------------------------------------------------------------------------
def test_online_normalizer_statistics_and_freeze():
    g = torch.Generator().manual_seed(0)
    data = 3.0 + 0.01 * torch.randn(600, 3, generator=g)
    mask = torch.rand(600, generator=g) < 0.7
    norm = OnlineNormalizer(3, max_steps=3)
    torch.testing.assert_close(norm(data), data)  # identity before any update
    for chunk, m in zip(data.split(200), mask.split(200), strict=True):
        norm.update(chunk, m)
    kept = data[mask]
    torch.testing.assert_close(norm.mean, kept.mean(0))
    torch.testing.assert_close(norm.std, kept.std(0, unbiased=False), rtol=1e-4, atol=0)
    torch.testing.assert_close(norm.inverse(norm(data)), data)
    before = {k: v.clone() for k, v in norm.state_dict().items()}
    norm.update(100 * torch.randn(50, 3))  # past max_steps: frozen
    for k, v in norm.state_dict().items():
        assert torch.equal(v, before[k]), k


def test_normalizers_accumulate_only_in_training_and_stop():
    spec = make_spec()
    target = make_target(spec)
    sim = make_sim(spec, normalizer_steps=2)
    norms = [sim.node_normalizer, sim.world_edge_normalizer, sim.mesh_edge_normalizer]
    norms.append(sim.output_normalizer)
    sim.eval()
    sim.training_loss(target, latent_for())
    sim.rollout(target, latent_for())
    assert all(int(n.steps) == 0 and float(n.count) == 0 for n in norms)
    sim.train()
    for _ in range(3):
        sim.training_loss(target, latent_for())
    assert all(int(n.steps) == 2 and float(n.count) > 0 for n in norms)
    # the output statistics are those of the predicted nodes' next velocities (noise ~7e-4)
    vel = (target.mesh_pos[:, 1:] - target.mesh_pos[:, :-1])[:, :, target.predicted[0]]
    torch.testing.assert_close(
        sim.output_normalizer.std, vel.reshape(-1, 2).std(0), rtol=0.3, atol=0
    )


def test_normalizers_are_saved_and_roundtrip_reproduces_the_rollout():
    spec = make_spec(has_load=True)
    target = make_target(spec)
    latent = latent_for()
    sim = make_sim(spec)
    warm_up(sim, target, latent)
    state = sim.state_dict()
    for name in ("node", "world_edge", "mesh_edge", "output"):
        for buf in ("count", "mean_", "m2", "steps"):
            assert f"{name}_normalizer.{buf}" in state
    assert float(state["output_normalizer.count"]) > 0
    fresh = state_roundtrip(sim, lambda: make_sim(spec, seed=1))
    assert torch.equal(fresh.output_normalizer.std, sim.output_normalizer.std)
    sim.eval()
    fresh.eval()
    torch.testing.assert_close(fresh.rollout(target, latent), sim.rollout(target, latent))


# ---- learning -----------------------------------------------------------------------------
def drift_target(spec: ModelSpec, latent: torch.Tensor, seed: int = 1) -> TargetBatch:
    """Free nodes drift at a constant velocity read from the latent; clamped / colliders as
    usual (the collider moves on its own path)."""
    target = random_task_batch(spec, batch_size=2, seed=seed).target
    x0 = target.mesh_pos[:, :1]
    T = target.mesh_pos.shape[1]
    velocity = 0.05 * latent[:, None, None, :2]  # per step, per sample
    pos = x0 + torch.arange(T, dtype=x0.dtype)[None, :, None, None] * velocity
    nt = target.node_type[:, None, :, None]
    pos = torch.where(nt == 2, target.mesh_pos, torch.where(nt == 1, x0.expand_as(pos), pos))
    return replace(target, mesh_pos=pos)


def test_overfits_a_latent_dependent_drift():
    spec = make_spec()
    latent = latent_for(seed=1)
    target = drift_target(spec, latent)
    x0 = target.mesh_pos[:, :1]
    stay = masked_rollout_mse(x0.expand_as(target.mesh_pos), target).item()
    sim = make_sim(spec)
    opt = torch.optim.Adam(sim.parameters(), lr=3e-3)
    losses = []
    for _ in range(150):
        opt.zero_grad()
        loss = sim.training_loss(target, latent)
        loss.backward()
        opt.step()
        losses.append(loss.item())
    sim.eval()
    with torch.no_grad():
        err = masked_rollout_mse(sim.rollout(target, latent), target).item()
    assert sum(losses[-10:]) < sum(losses[:10]) / 5
    assert err < stay / 50, (err, stay)
