"""Baseline context encoders: the Oracle (true parameters) and MaNGO's mesh-context encoder.

Shapes, gradients, masking of padded contexts and nodes, permutation invariance over nodes;
the generic contract (build, forward, backward, save/load) is in tests/test_plugins.py.
"""

from __future__ import annotations

import pytest
import torch

from peach.data.batch import TaskBatch
from peach.data.random_batch import random_task_batch
from peach.errors import ConfigError, DataError
from peach.interfaces import ModelSpec
from peach_plugins.aggregators.mean_aggregator import MeanAggregator
from peach_plugins.encoders.mango_mesh_encoder import MangoMeshEncoder, TemporalCNN
from peach_plugins.encoders.oracle_encoder import OracleEncoder

SPEC = ModelSpec(dim=2, n_params=3, n_frames=13, n_observed=4, n_points=16, latent_dim=8)
SMALL = dict(width=16, cnn_widths=(8, 8, 16, 16))
N_NODES = 12


def _batch(seed: int = 0, **kw) -> TaskBatch:
    kw = {"batch_size": 2, "n_context": 3, "n_nodes": N_NODES, "n_queries": 4, **kw}
    return random_task_batch(SPEC, seed=seed, **kw)


def _mango(seed: int = 0, **kw) -> MangoMeshEncoder:
    torch.manual_seed(seed)
    return MangoMeshEncoder(SPEC, **{**SMALL, **kw})


def _with_mesh(batch: TaskBatch, pos: torch.Tensor, node_mask: torch.Tensor) -> TaskBatch:
    ctx = batch.context
    new_ctx = type(ctx)(**{**vars(ctx), "mesh_pos": pos, "mesh_node_mask": node_mask})
    return type(batch)(**{**vars(batch), "context": new_ctx})


# ---------------------------------------------------------------- MaNGO mesh encoder


def test_mango_shapes_and_gradients():
    enc, batch = _mango(), _batch()
    assert enc.consumes == "mesh" and enc.provides_latent and enc.latent_dim == SPEC.latent_dim
    out = enc(batch)
    assert out.latents.shape == (2, 3, SPEC.latent_dim)
    assert out.tokens is None and out.token_pos is None
    assert torch.isfinite(out.latents).all()
    out.latents.square().sum().backward()
    for name, p in enc.named_parameters():
        assert p.grad is not None and p.grad.abs().sum() > 0, f"no gradient reached {name}"


@pytest.mark.parametrize("n_frames", [1, 2, 5, 13, 16, 52])
def test_mango_any_number_of_frames(n_frames):
    spec = ModelSpec(dim=3, n_params=2, n_frames=n_frames, n_observed=2, n_points=8, latent_dim=4)
    torch.manual_seed(0)
    enc = MangoMeshEncoder(spec, **SMALL)
    batch = random_task_batch(spec, batch_size=1, n_context=2, n_nodes=5, n_queries=2)
    lat = enc(batch).latents
    assert lat.shape == (1, 2, 4) and torch.isfinite(lat).all()


def test_temporal_cnn_pooling():
    torch.manual_seed(0)
    cnn = TemporalCNN(4, (8, 8, 8, 8), n_pool=4)
    pools = [m for m in cnn.net if isinstance(m, torch.nn.MaxPool1d)]
    assert len(pools) == 4 and cnn.out_dim == 8
    assert cnn(torch.randn(3, 4, 52)).shape == (3, 8)
    assert len([m for m in TemporalCNN(4, (8, 8), n_pool=1).net if "Pool" in type(m).__name__]) == 1
    with pytest.raises(ConfigError):
        TemporalCNN(4, (8, 8), n_pool=3)


def test_mango_padded_contexts_are_zero_and_inert():
    enc, batch = _mango(), _batch()
    mask = batch.context.mask
    assert not mask[0, -1] and mask.sum() == 5  # random_task_batch pads the last context of row 0
    enc.eval()
    ref = enc(batch).latents
    assert (ref[0, -1] == 0).all()
    pos = batch.context.mesh_pos.clone()
    pos[0, -1] = float("nan")
    node_mask = batch.context.mesh_node_mask.clone()
    node_mask[0, -1, : N_NODES // 2] = False
    out = enc(_with_mesh(batch, pos, node_mask)).latents
    assert torch.isfinite(out).all()
    torch.testing.assert_close(out, ref, rtol=0, atol=0)
    # and in training mode the gradient stays finite
    enc.train()
    enc(_with_mesh(batch, pos, node_mask)).latents.square().sum().backward()
    assert all(torch.isfinite(p.grad).all() for p in enc.parameters())


def test_mango_contexts_are_independent():
    enc, batch = _mango(), _batch()
    enc.eval()
    ref = enc(batch).latents
    pos = batch.context.mesh_pos.clone()
    pos[1, 0] += 0.5 * torch.randn_like(pos[1, 0])
    out = enc(_with_mesh(batch, pos, batch.context.mesh_node_mask)).latents
    assert not torch.allclose(out[1, 0], ref[1, 0])
    keep = torch.ones(2, 3, dtype=torch.bool)
    keep[1, 0] = False
    torch.testing.assert_close(out[keep], ref[keep], rtol=0, atol=0)


def test_mango_node_permutation_invariance():
    enc, batch = _mango(), _batch()
    enc.eval()
    ref = enc(batch).latents
    perm = torch.randperm(N_NODES, generator=torch.Generator().manual_seed(1))
    ctx = batch.context
    out = enc(_with_mesh(batch, ctx.mesh_pos[:, :, :, perm], ctx.mesh_node_mask[:, :, perm]))
    torch.testing.assert_close(out.latents, ref, rtol=1e-5, atol=1e-6)


def test_mango_masked_fake_nodes_change_nothing():
    enc, batch = _mango(), _batch()
    enc.eval()
    ref = enc(batch).latents
    ctx = batch.context
    b, c, t, _, d = ctx.mesh_pos.shape
    fake = 100 * torch.randn(b, c, t, 5, d)
    fake[0, 1, :, 0] = float("nan")
    pos = torch.cat([ctx.mesh_pos, fake], dim=3)
    node_mask = torch.cat([ctx.mesh_node_mask, torch.zeros(b, c, 5, dtype=torch.bool)], dim=2)
    out = enc(_with_mesh(batch, pos, node_mask)).latents
    torch.testing.assert_close(out, ref, rtol=1e-6, atol=1e-7)
    # the mask is honoured, not ignored: unmasking them does change the latents
    everything = torch.ones_like(node_mask)
    assert not torch.allclose(enc(_with_mesh(batch, pos.nan_to_num(), everything)).latents, ref)


def test_mango_uses_trajectory_not_only_x0():
    enc, batch = _mango(), _batch()
    enc.eval()
    ref = enc(batch).latents
    pos = batch.context.mesh_pos.clone()
    pos[:, :, 1:] += 0.1  # same initial state, different motion
    out = enc(_with_mesh(batch, pos, batch.context.mesh_node_mask)).latents
    assert not torch.allclose(out[batch.context.mask], ref[batch.context.mask])


def test_mango_needs_mesh_context():
    batch = _batch()
    with pytest.raises(DataError, match="mesh context"):
        _mango()(_with_mesh(batch, None, None))


def test_mango_default_parameter_count():
    spec = ModelSpec(dim=2, n_params=2, n_frames=52, n_observed=4, n_points=16, latent_dim=128)
    enc = MangoMeshEncoder(spec)
    n = sum(p.numel() for p in enc.parameters())
    # cnn 4->32->64->64->128 (k3): 416 + 6208 + 12352 + 24704; node mlp 130->128->128: 33280;
    # set mlp 128->128->128: 33024
    assert n == 416 + 6208 + 12352 + 24704 + 33280 + 33024
    batch = random_task_batch(spec, batch_size=1, n_context=2, n_nodes=106, n_queries=2)
    with torch.no_grad():
        assert enc(batch).latents.shape == (1, 2, 128)


# ---------------------------------------------------------------- Oracle


def test_oracle_returns_the_params():
    enc, batch = OracleEncoder(SPEC), _batch()
    assert enc.consumes == "params" and enc.latent_dim == SPEC.n_params and enc.provides_latent
    assert list(enc.parameters()) == [] and enc.state_dict() == {}
    lat = enc(batch).latents
    assert lat.shape == (2, 3, SPEC.n_params)
    for c in range(3):  # every context, padded ones included
        torch.testing.assert_close(lat[:, c], batch.params, rtol=0, atol=0)
    task = MeanAggregator(SPEC)(lat, batch.context.mask)
    torch.testing.assert_close(task, batch.params)  # a mean of equal values
    with torch.no_grad():
        assert not enc(batch).latents.requires_grad


def test_oracle_gradient_reaches_params_when_asked():
    enc, batch = OracleEncoder(SPEC), _batch()
    params = batch.params.clone().requires_grad_(True)
    lat = enc(type(batch)(**{**vars(batch), "params": params})).latents
    lat.sum().backward()
    torch.testing.assert_close(params.grad, torch.full_like(params, 3.0))


def test_oracle_accepts_no_hparams():
    with pytest.raises(TypeError):
        OracleEncoder(SPEC, width=16)


def test_mango_displacement_scale_divides_the_motion():
    batch = _batch(seed=3)
    pos = batch.context.mesh_pos
    x0 = pos[:, :, :1]
    spec = ModelSpec(**{**vars(SPEC), "disp_scale": 0.05})
    torch.manual_seed(0)
    scaled = MangoMeshEncoder(spec, **SMALL)  # "auto": spec.disp_scale
    torch.manual_seed(0)
    plain = MangoMeshEncoder(spec, **SMALL, displacement_scale=1.0)
    assert scaled.displacement_scale == 0.05
    shrunk = _with_mesh(batch, x0 + (pos - x0) / 0.05, batch.context.mesh_node_mask)
    torch.testing.assert_close(scaled(batch).latents, plain(shrunk).latents)
    assert not torch.allclose(scaled(batch).latents, plain(batch).latents)
    for bad in (0.0, -1.0, "rms", None, float("nan"), True):
        with pytest.raises(ConfigError, match="displacement_scale"):
            MangoMeshEncoder(spec, **SMALL, displacement_scale=bad)
