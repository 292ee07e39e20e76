"""PEACH encoder, aggregators and aux losses: shapes, gradients, invariances, masking, and the
FPS / KNN / Fourier building blocks against brute-force references."""

from __future__ import annotations

import dataclasses
import math

import numpy as np
import pytest
import torch

from peach.data.random_batch import random_task_batch
from peach.errors import ConfigError
from peach.interfaces.spec import ModelSpec
from peach_plugins.aggregators.max_aggregator import MaxAggregator
from peach_plugins.aggregators.mean_aggregator import MeanAggregator
from peach_plugins.aggregators.softmax_aggregator import SoftmaxAggregator
from peach_plugins.aux_losses.param_loss import ParamLoss
from peach_plugins.aux_losses.sdf_loss import SdfLoss
from peach_plugins.encoders.none_encoder import NoContextEncoder
from peach_plugins.encoders.peach_encoder import PeachEncoder
from peach_plugins.encoders.peach_encoder.patches import (
    batched_gather,
    farthest_point_sample,
    fps_start_index,
    knn,
    knn_framewise,
)
from peach_plugins.nn.fourier import FourierFeatures, geometric_wavelengths

SPEC = ModelSpec(dim=2, n_params=3, n_frames=10, n_observed=6, n_points=64, latent_dim=32)
SMALL = dict(token_dim=32, tokenizer_widths=(16, 32, 32), n_frequencies=4)
AGGREGATORS = [SoftmaxAggregator, MeanAggregator, MaxAggregator]


def _models(seed: int = 0, **enc_kw):
    torch.manual_seed(seed)
    enc = PeachEncoder(SPEC, **{**SMALL, **enc_kw})
    sdf = SdfLoss(SPEC, SPEC.latent_dim, tau=enc.tau, token_dim=enc.token_dim, max_queries=32)
    return enc, sdf, ParamLoss(SPEC, SPEC.latent_dim)


def _batch(seed: int = 0):
    return random_task_batch(SPEC, batch_size=2, n_context=3, n_queries=16, seed=seed)


# ---------------------------------------------------------------- shapes and gradients


@pytest.mark.parametrize(
    ("kw", "n_tokens"),
    [({}, round(0.1 * 6 * 64)), ({"frame_stride": 2, "points_per_frame": 32}, 10)],
)
def test_output_shapes(kw, n_tokens):
    enc, sdf, param = _models(**kw)
    batch = _batch()
    out = enc(batch)
    assert out.latents.shape == (2, 3, SPEC.latent_dim)
    assert out.tokens.shape == (2, 3, n_tokens, 32)
    assert out.token_pos.shape == (2, 3, n_tokens, SPEC.dim + 1)
    # token positions are points of the context in space-time, time scaled by tau
    t = out.token_pos[1, 0, :, -1] / enc.tau
    assert torch.isin(t, batch.context.pc_time[1, 0]).all()
    latent = SoftmaxAggregator(SPEC)(out.latents, batch.context.mask)
    assert latent.shape == (2, SPEC.latent_dim)
    assert param.predict(latent).shape == (2, SPEC.n_params)
    for loss in (sdf(out, latent, batch), param(out, latent, batch)):
        assert loss.dim() == 0 and torch.isfinite(loss)
    assert set(param.metrics()) == {"param_mse"}
    assert "sdf_loss" in sdf.metrics()


def test_sdf_queries_only_the_frames_with_tokens():
    """With a frame stride, the SDF loss is blind to the frames the encoder skipped (and sees
    them with ``query_frames="all"``)."""
    enc, _, _ = _models(frame_stride=2)
    batch = _batch()
    out = enc(batch)
    assert out.frames.tolist() == [0, 2, 4]
    latent = SoftmaxAggregator(SPEC)(out.latents, batch.context.mask)
    kw = dict(tau=enc.tau, token_dim=enc.token_dim, max_queries=None)
    torch.manual_seed(0)
    seen, every = SdfLoss(SPEC, SPEC.latent_dim, **kw), SdfLoss(SPEC, SPEC.latent_dim, **kw)
    every.load_state_dict(seen.state_dict())
    every.query_frames = "all"
    ref_seen, ref_every = seen(out, latent, batch), every(out, latent, batch)
    skipped = batch.context.sdf_value.clone()
    skipped[:, :, 1::2] = -skipped[:, :, 1::2] + 5.0  # other targets on the skipped frames
    changed = dataclasses.replace(
        batch, context=dataclasses.replace(batch.context, sdf_value=skipped)
    )
    assert torch.equal(seen(out, latent, changed), ref_seen)
    assert not torch.allclose(every(out, latent, changed), ref_every)
    with pytest.raises(ConfigError, match="query_frames"):
        SdfLoss(SPEC, SPEC.latent_dim, query_frames="odd")


def test_gradients_reach_all_parameters():
    enc, sdf, param = _models()
    agg = SoftmaxAggregator(SPEC)
    batch = _batch()
    out = enc(batch)
    latent = agg(out.latents, batch.context.mask)
    (latent.square().mean() + sdf(out, latent, batch) + param(out, latent, batch)).backward()
    for module in (enc, sdf, param, agg):
        for name, p in module.named_parameters():
            assert p.grad is not None, name
            assert torch.isfinite(p.grad).all(), name
            if p.dim() >= 2:  # every weight matrix gets a signal
                assert p.grad.abs().sum() > 0, name


def test_fps_backends_give_the_same_encoding():
    batch = _batch()
    outs = []
    for backend in ("fpsample", "numpy", "torch"):
        enc, _, _ = _models(points_per_frame=40, fps_backend=backend)
        enc.eval()
        with torch.no_grad():
            outs.append(enc(batch))
    for other in outs[1:]:
        torch.testing.assert_close(outs[0].latents, other.latents)
        torch.testing.assert_close(outs[0].token_pos, other.token_pos)


def test_no_context_encoder():
    enc = NoContextEncoder(SPEC, unused=1)
    assert enc.consumes == "none" and enc.latent_dim == 0 and not enc.provides_latent
    assert enc(_batch()).latents is None


# ---------------------------------------------------------------- invariances


@pytest.mark.parametrize("cls", AGGREGATORS)
def test_aggregators_permutation_invariant_over_contexts(cls):
    torch.manual_seed(0)
    x = torch.randn(4, 5, 8)
    mask = torch.rand(4, 5) < 0.6
    mask[:, 0] = True
    agg = cls(SPEC)
    perm = torch.randperm(5)
    torch.testing.assert_close(agg(x, mask), agg(x[:, perm], mask[:, perm]))


@pytest.mark.parametrize("kw", [{}, {"points_per_frame": 40}])
def test_encoder_invariant_to_point_order_within_frames(kw):
    enc, _, _ = _models(**kw)
    enc.eval()
    batch = _batch()
    ctx = batch.context
    b, c, k, p, _ = ctx.pc_pos.shape
    perm = torch.argsort(torch.rand(b, c, k, p), dim=-1)  # an independent shuffle per frame
    shuffled = _batch()
    shuffled.context.pc_pos = torch.gather(ctx.pc_pos, 3, perm[..., None].expand_as(ctx.pc_pos))
    shuffled.context.pc_type = torch.gather(ctx.pc_type, 3, perm)
    with torch.no_grad():
        a, s = enc(batch), enc(shuffled)
    torch.testing.assert_close(a.latents, s.latents, atol=1e-5, rtol=1e-4)
    torch.testing.assert_close(a.tokens, s.tokens, atol=1e-5, rtol=1e-4)
    torch.testing.assert_close(a.token_pos, s.token_pos)


# ---------------------------------------------------------------- masking


def _losses_and_latents(enc, sdf, param, aggs, batch):
    torch.manual_seed(123)  # same SDF query subset in both calls
    out = enc(batch)
    res = [agg(out.latents, batch.context.mask) for agg in aggs]
    res += [sdf(out, res[0], batch), param(out, res[0], batch)]
    return out, res


def test_padded_context_changes_nothing():
    enc, sdf, param = _models()
    aggs = [cls(SPEC) for cls in AGGREGATORS]
    for m in (enc, sdf, param):
        m.train()  # BatchNorm batch statistics and random SDF queries: the harder case
    batch = _batch()
    assert not batch.context.mask[0, -1]
    out_a, res_a = _losses_and_latents(enc, sdf, param, aggs, batch)
    other = _batch()
    ctx = other.context
    ctx.pc_pos[0, -1] = float("nan")  # garbage in the padded context
    ctx.pc_type[0, -1] = 1 - ctx.pc_type[0, -1]
    ctx.sdf_query[0, -1] = 1e6
    ctx.sdf_value[0, -1] = float("nan")
    out_b, res_b = _losses_and_latents(enc, sdf, param, aggs, other)
    for a, b in zip(res_a, res_b, strict=True):
        torch.testing.assert_close(a, b)
    for t in (out_b.latents, out_b.tokens, out_b.token_pos):
        assert torch.isfinite(t).all()


@pytest.mark.parametrize("cls", AGGREGATORS)
def test_aggregators_ignore_padded_latents(cls):
    x = torch.randn(2, 4, 6)
    mask = torch.tensor([[True, True, False, False], [True, False, True, True]])
    y = x.clone()
    y[~mask] = float("nan")
    agg = cls(SPEC)
    torch.testing.assert_close(agg(x, mask), agg(y, mask))
    ref = torch.stack([agg(x[i : i + 1, mask[i]], mask[i : i + 1, mask[i]])[0] for i in range(2)])
    torch.testing.assert_close(agg(x, mask), ref)


def test_softmax_aggregator_formula():
    x = torch.randn(1, 3, 4)
    agg = SoftmaxAggregator(SPEC)
    with torch.no_grad():
        agg.beta.fill_(2.5)
    w = torch.exp(2.5 * x) / torch.exp(2.5 * x).sum(1, keepdim=True)
    torch.testing.assert_close(agg(x, torch.ones(1, 3, dtype=torch.bool)), (w * x).sum(1))


# ---------------------------------------------------------------- FPS / KNN / Fourier


def _fps_reference(points: np.ndarray, n: int, start: int) -> np.ndarray:
    out = [start]
    d = np.full(len(points), np.inf)
    for _ in range(n - 1):
        d = np.minimum(d, ((points - points[out[-1]]) ** 2).sum(-1))
        out.append(int(np.argmax(d)))
    return np.array(out)


@pytest.mark.parametrize("backend", ["fpsample", "numpy", "torch"])
@pytest.mark.parametrize("dim", [3, 4])
def test_fps_matches_brute_force(backend, dim):
    torch.manual_seed(dim)
    pts = torch.randn(3, 300, dim)
    idx = farthest_point_sample(pts, 30, backend=backend)
    start = fps_start_index(pts)
    for g in range(3):
        centroid = pts[g].double().mean(0)
        assert start[g] == (pts[g].double() - centroid).square().sum(-1).argmin()
        ref = _fps_reference(pts[g].numpy().astype(np.float32), 30, int(start[g]))
        np.testing.assert_array_equal(idx[g].numpy(), ref)
    # more picks than points: all points first, then cyclic repetition
    few = farthest_point_sample(pts[:, :5], 8, backend=backend)
    assert sorted(few[0, :5].tolist()) == list(range(5))
    assert torch.equal(few[:, 5:], few[:, :3])


def test_fps_backends_break_ties_alike():
    """A ray-cast flat surface is a regular grid: many points are exactly equally far. Every
    backend takes the last of them (fpsample's rule), so a cloud's picks do not depend on
    how many clouds are sampled together (``auto`` switches backend by that count)."""
    xs = torch.arange(16.0) * 0.1
    grid = torch.stack(torch.meshgrid(xs, xs, indexing="ij"), -1).reshape(-1, 2)
    pts = torch.cat([grid, torch.zeros(256, 1)], -1).expand(3, -1, -1).contiguous()
    picks = {b: farthest_point_sample(pts, 40, backend=b) for b in ("fpsample", "numpy", "torch")}
    assert torch.equal(picks["numpy"], picks["fpsample"])
    assert torch.equal(picks["torch"], picks["fpsample"])
    many = pts[:1].expand(20, -1, -1).contiguous()  # auto: numpy from 16 clouds on
    assert torch.equal(farthest_point_sample(many, 40)[:3], picks["fpsample"])


def test_fps_start_and_picks_independent_of_order():
    torch.manual_seed(1)
    pts = torch.randn(2, 200, 3)
    perm = torch.randperm(200)
    a = farthest_point_sample(pts, 20)
    b = farthest_point_sample(pts[:, perm], 20)
    assert torch.equal(a, perm[b])


def test_knn_matches_brute_force():
    torch.manual_seed(2)
    q, p = torch.randn(3, 50, 4, dtype=torch.float64), torch.randn(3, 120, 4, dtype=torch.float64)
    ref = torch.cdist(q, p).argsort(dim=-1)[..., :7]
    assert torch.equal(knn(q, p, 7, max_elements=3 * 120 * 8), ref)  # several chunks
    assert knn(q, p[:, :4], 6).shape == (3, 50, 6)  # fewer points than k: cyclic


@pytest.mark.parametrize("tau", [16.0, 1.0, 0.0])
def test_knn_framewise_matches_brute_force(tau):
    torch.manual_seed(3)
    g, k, p = 2, 5, 40
    ftime = torch.sort(torch.rand(g, k), dim=1).values * tau
    pos = torch.cat([torch.randn(g, k, p, 2), ftime[..., None, None].expand(g, k, p, 1)], -1)
    pts = pos.reshape(g, k * p, 3).double()
    centre_idx = farthest_point_sample(pts, 20)
    centres = batched_gather(pts, centre_idx)
    ref = torch.cdist(centres, pts).argsort(dim=-1)[..., :9]
    got = knn_framewise(centres, centre_idx // p, pts, ftime.double(), 9)
    assert torch.equal(got, ref)


def test_fourier_features_formula():
    lmin, lmax, n = 0.05, 3.0, 5
    ff = FourierFeatures(2, n, lmin, lmax)
    x = torch.randn(7, 2, dtype=torch.float64)
    lam = [lmax * (lmin / lmax) ** ((k - 1) / (n - 1)) for k in range(1, n + 1)]
    ref = torch.stack(
        [
            torch.stack(
                [f(2 * math.pi * x[:, i] / lam_k) for lam_k in lam for f in (torch.sin, torch.cos)],
                dim=-1,
            )
            for i in range(2)
        ],
        dim=1,
    ).reshape(7, 2 * 2 * n)
    torch.testing.assert_close(ff(x), ref)
    torch.testing.assert_close(ff(x.float()), ref.float(), atol=1e-4, rtol=1e-4)
    wl = geometric_wavelengths(n, lmin, lmax)
    assert math.isclose(wl[0], lmax) and math.isclose(wl[-1], lmin)
    assert ff(x.float()).shape == (7, ff.out_dim) and ff.out_dim == 2 * 2 * n
