"""PSTNet baseline encoder: ball query and FPS against brute-force references, the PST
convolution against a direct per-anchor evaluation, shapes, gradients, padded contexts.

Ball query is order dependent by definition (the first k hits in index order), so there is no
permutation-invariance test; the generic plugin contract is repeated here because the entry
point is registered separately (tests/test_plugins.py then covers it too).
"""

from __future__ import annotations

import io
import math

import pytest
import torch

from peach.data.batch import TaskBatch
from peach.data.random_batch import random_task_batch
from peach.errors import ConfigError
from peach.interfaces import ContextEncoder, ModelSpec
from peach_plugins.encoders.peach_encoder.patches import fpsample
from peach_plugins.encoders.pstnet import PstnetEncoder
from peach_plugins.encoders.pstnet.ball_query import ball_query
from peach_plugins.encoders.pstnet.pst_conv import PSTConv, fps, temporal_windows

SPEC = ModelSpec(dim=2, n_params=2, n_frames=8, n_observed=6, n_points=48, latent_dim=16)
SPEC3 = ModelSpec(dim=3, n_params=2, n_frames=8, n_observed=5, n_points=40, latent_dim=8)
SMALL = dict(mid_widths=(4, 6, 8, 8), out_widths=(6, 8, 8, 12))


# ---------------------------------------------------------------- brute-force references


def ref_ball_query(query, points, radius, k, empty="index0"):
    """Pure Python: first k indices within radius in index order, repeat the first hit."""
    out = []
    for qs, ps in zip(query.tolist(), points.tolist(), strict=True):
        rows = []
        for q in qs:
            d = [math.dist(q, p) for p in ps]
            hits = [j for j, dj in enumerate(d) if dj < radius][:k]
            if not hits:
                hits = [0 if empty == "index0" else min(range(len(ps)), key=d.__getitem__)]
            rows.append(hits + [hits[0]] * (k - len(hits)))
        out.append(rows)
    return torch.tensor(out, dtype=torch.long)


def ref_fps(points, n, start):
    """Pure Python FPS: next pick = farthest (first on ties) from the picks so far."""
    out = []
    for ps, s in zip(points.tolist(), start, strict=True):
        picks, min_d = [s], [math.inf] * len(ps)
        while len(picks) < n:
            last = ps[picks[-1]]
            for j, p in enumerate(ps):
                min_d[j] = min(min_d[j], sum((a - b) ** 2 for a, b in zip(p, last, strict=True)))
            picks.append(max(range(len(ps)), key=min_d.__getitem__))
        out.append(picks)
    return torch.tensor(out, dtype=torch.long)


def _clouds(g=3, n=60, d=2, seed=0):
    """Random clouds with a dense cluster (more than k hits) and isolated points (none)."""
    gen = torch.Generator().manual_seed(seed)
    pts = torch.rand(g, n, d, generator=gen)
    pts[:, 5:30] = 0.5 + 0.03 * torch.rand(g, 25, d, generator=gen)  # cluster
    pts[:, 40] = 5.0  # isolated: only itself within the radius
    pts[:, 50] = -3.0
    return pts


# ---------------------------------------------------------------- ball query


@pytest.mark.parametrize("d", [2, 3])
@pytest.mark.parametrize("empty", ["index0", "nearest"])
def test_ball_query_matches_reference(d, empty):
    pts = _clouds(d=d, seed=d)
    gen = torch.Generator().manual_seed(1)
    q = torch.cat(
        [
            pts[:, [40, 50, 7, 12, 0, 1, 2, 33]],  # isolated, in the cluster, random
            torch.rand(3, 6, d, generator=gen),  # off-cloud queries
            torch.full((3, 2, d), 9.0),  # no point within the radius at all
        ],
        dim=1,
    )
    for radius, k in [(0.1, 8), (0.25, 4), (0.05, 16), (2.0, 70)]:  # k > N in the last
        got = ball_query(q, pts, radius, k, empty=empty)
        assert got.shape == (3, 16, k) and got.dtype == torch.long
        torch.testing.assert_close(got, ref_ball_query(q, pts, radius, k, empty), rtol=0, atol=0)
    got = ball_query(q, pts, 0.1, 8, empty=empty)
    assert (got[:, 0] == 40).all() and (got[:, 1] == 50).all()  # isolated anchors: itself only
    assert (got[:, 2] >= 5).all() and (got[:, 2] < 30).all()  # the cluster has > 8 hits
    assert len(set(got[0, 2].tolist())) == 8
    if empty == "index0":
        assert (got[:, -2:] == 0).all()


def test_ball_query_chunking_is_exact():
    pts = _clouds(g=4, n=56, seed=3)
    q = pts[:, ::3]
    full = ball_query(q, pts, 0.2, 6)
    for max_elements in (1, 37, 56 * 19 * 2 + 1):  # query chunks, one cloud, several clouds
        torch.testing.assert_close(ball_query(q, pts, 0.2, 6, max_elements=max_elements), full)


def test_ball_query_is_order_dependent_by_definition():
    pts = _clouds(g=1, n=60, seed=4)
    q = pts[:, 10:11]
    perm = torch.randperm(60, generator=torch.Generator().manual_seed(0))
    a = ball_query(q, pts, 0.5, 4)
    b = perm[ball_query(q, pts[:, perm], 0.5, 4)]
    inside = set((pts[0] - q[0]).norm(dim=-1).lt(0.5).nonzero().squeeze(1).tolist())
    assert set(a.flatten().tolist()) <= inside and set(b.flatten().tolist()) <= inside
    assert a.flatten().tolist() == sorted(inside)[:4]  # index order, not distance order


# ---------------------------------------------------------------- FPS


@pytest.mark.parametrize("backend", ["torch", "fpsample"])
@pytest.mark.parametrize("start", ["first", "centroid"])
def test_fps_matches_reference(backend, start):
    if backend == "fpsample" and fpsample is None:
        pytest.skip("fpsample not installed")
    for d in (2, 3):
        pts = torch.rand(3, 40, d, generator=torch.Generator().manual_seed(d))
        got = fps(pts, 12, start, backend)
        if start == "first":
            first = [0] * 3
        else:
            c = pts.double().mean(1, keepdim=True)
            first = (pts.double() - c).square().sum(-1).argmin(1).tolist()
        torch.testing.assert_close(got, ref_fps(pts, 12, first), rtol=0, atol=0)


# ---------------------------------------------------------------- PST convolution


def test_temporal_windows():
    centre, window = temporal_windows(6, 3, 2, (1, 0))  # padded: 0 0 1 2 3 4 5
    assert centre.tolist() == [0, 2, 4]
    assert window.tolist() == [[0, 0, 1], [1, 2, 3], [3, 4, 5]]
    centre, window = temporal_windows(3, 3, 1, (1, 0))  # padded: 0 0 1 2
    assert window.tolist() == [[0, 0, 1], [0, 1, 2]] and centre.tolist() == [0, 1]
    assert temporal_windows(5, 1)[1].tolist() == [[0], [1], [2], [3], [4]]
    assert temporal_windows(1, 3, 1, (1, 0))[1].shape == (0, 3)
    enc = PstnetEncoder(ModelSpec(2, 2, 8, 26, 512, 64))  # the paper table at K = 26
    frames = [26]
    for layer in enc.layers:
        frames.append(layer.n_output_frames(frames[-1]))
    assert frames == [26, 26, 13, 12, 12]


def _naive_pst(conv: PSTConv, xyz, feat):
    """Direct evaluation, one anchor at a time: z = W_d (x_n - x_a) + W_f f_n, max over n."""
    g, n_frames, n, _ = xyz.shape
    centre, window = temporal_windows(
        n_frames, conv.temporal_kernel, conv.temporal_stride, conv.temporal_padding
    )
    m = conv.n_anchors(n)
    out_xyz, out_feat = [], []
    for b in range(g):
        seq_xyz, seq_feat = [], []
        for o in range(centre.numel()):
            first = [0] if conv.fps_start == "first" else None
            sel = ref_fps(xyz[b, centre[o]][None], m, first)[0]
            anchors = xyz[b, centre[o], sel]  # [M, D]
            s = []
            for f in window[o].tolist():
                nbr = ref_ball_query(anchors[None], xyz[b, f][None], conv.radius, conv.n_samples)
                rows = []
                for a in range(m):
                    z = conv.displacement(xyz[b, f, nbr[0, a]] - anchors[a])
                    z = z + conv.feature(feat[b, f, nbr[0, a]])
                    rows.append(z.max(dim=0).values)
                s.append(torch.relu(conv.spatial_norm(torch.stack(rows))))
            y = torch.relu(conv.out_norm(conv.temporal(torch.cat(s, dim=-1))))
            seq_xyz.append(anchors)
            seq_feat.append(y)
        out_xyz.append(torch.stack(seq_xyz))
        out_feat.append(torch.stack(seq_feat))
    return torch.stack(out_xyz), torch.stack(out_feat)


@pytest.mark.parametrize("kt,ts,pad", [(3, 2, (1, 0)), (3, 1, (1, 0)), (1, 1, (0, 0))])
def test_pst_conv_matches_direct_evaluation(kt, ts, pad):
    torch.manual_seed(0)
    conv = PSTConv(2, 3, 5, 7, 0.3, 4, kt, 2, ts, pad, fps_backend="torch")
    for norm in (conv.spatial_norm, conv.out_norm):  # non-trivial eval-mode statistics
        norm.running_mean.uniform_(-0.5, 0.5)
        norm.running_var.uniform_(0.5, 2.0)
        norm.weight.data.uniform_(0.5, 1.5)
        norm.bias.data.uniform_(-0.2, 0.2)
    conv.eval()
    gen = torch.Generator().manual_seed(1)
    xyz = torch.rand(2, 5, 12, 2, generator=gen)
    feat = torch.randn(2, 5, 12, 3, generator=gen)
    got_xyz, got = conv(xyz, feat)
    with torch.no_grad():
        ref_xyz, ref = _naive_pst(conv, xyz, feat)
    assert got.shape == (2, len(temporal_windows(5, kt, ts, pad)[0]), 6, 7)
    torch.testing.assert_close(got_xyz, ref_xyz)
    torch.testing.assert_close(got, ref, rtol=1e-5, atol=1e-5)


# ---------------------------------------------------------------- encoder


def _encoder(spec=SPEC, seed=0, **kw) -> PstnetEncoder:
    torch.manual_seed(seed)
    return PstnetEncoder(spec, **{"radius": 0.3, **SMALL, **kw})


def _batch(spec=SPEC, seed=0, **kw) -> TaskBatch:
    b = random_task_batch(spec, **{"batch_size": 2, "n_context": 3, "seed": seed, **kw})
    b.context.pc_pos = b.context.pc_pos * 0.3  # about unit scale, so balls hold neighbours
    return b


def _with_pos(batch: TaskBatch, pos: torch.Tensor) -> TaskBatch:
    ctx = type(batch.context)(**{**vars(batch.context), "pc_pos": pos})
    return type(batch)(**{**vars(batch), "context": ctx})


def test_defaults_and_parameter_count():
    enc = PstnetEncoder(ModelSpec(2, 2, 8, 26, 512, 64))
    assert enc.consumes == "points" and enc.provides_latent and enc.latent_dim == 64
    assert [(c.in_dim, c.mid_dim, c.out_dim) for c in enc.layers] == [
        (2, 16, 32),  # in 0 (coordinates) + 2 one-hot point-type channels
        (32, 48, 64),
        (64, 96, 128),
        (128, 192, 256),
    ]
    assert [c.radius for c in enc.layers] == pytest.approx([0.1, 0.2, 0.4, 0.4])
    assert [c.temporal_kernel for c in enc.layers] == [1, 3, 3, 1]
    assert [c.temporal_stride for c in enc.layers] == [1, 2, 1, 1]
    assert [c.spatial_stride for c in enc.layers] == [2, 2, 2, 2]
    assert [c.temporal_padding for c in enc.layers] == [(0, 0), (1, 0), (1, 0), (0, 0)]
    assert all(c.n_samples == 16 for c in enc.layers)
    assert sum(p.numel() for p in enc.parameters()) == 146_848


@pytest.mark.parametrize("spec", [SPEC, SPEC3], ids=["2d", "3d"])
def test_shapes_gradients_and_roundtrip(spec):
    enc, batch = _encoder(spec), _batch(spec)
    assert isinstance(enc, ContextEncoder)
    out = enc(batch)
    assert out.latents.shape == (2, 3, spec.latent_dim)
    assert out.tokens is None and out.token_pos is None
    assert torch.isfinite(out.latents).all()
    out.latents.square().sum().backward()
    for name, p in enc.named_parameters():
        assert p.grad is not None and p.grad.abs().sum() > 0, f"no gradient reached {name}"
    buf = io.BytesIO()
    torch.save(enc.state_dict(), buf)
    buf.seek(0)
    fresh = _encoder(spec, seed=1)
    fresh.load_state_dict(torch.load(buf, weights_only=True))
    enc.eval()
    fresh.eval()
    torch.testing.assert_close(enc(batch).latents, fresh(batch).latents)


def test_anchor_shapes_per_layer():
    enc, batch = _encoder(), _batch()
    seen = []
    for layer in enc.layers:
        layer.register_forward_hook(lambda m, i, o: seen.append((tuple(o[0].shape), o[1].shape)))
    enc(batch)
    # 5 real contexts; K = 6 -> 6, 3, 2, 2 frames; P = 48 -> 24, 12, 6, 3 anchors
    assert [s[0] for s in seen] == [(5, 6, 24, 2), (5, 3, 12, 2), (5, 2, 6, 2), (5, 2, 3, 2)]
    assert [s[1][-1] for s in seen] == list(SMALL["out_widths"])


@pytest.mark.parametrize("train", [True, False])
def test_padded_contexts_change_nothing(train):
    enc, batch = _encoder(), _batch()
    enc.train(train)
    mask = batch.context.mask
    assert not mask[0, -1] and mask.sum() == 5
    ref = enc(batch).latents
    assert (ref[0, -1] == 0).all() and torch.isfinite(ref).all()
    pos = batch.context.pc_pos.clone()
    pos[~mask] = float("nan")  # garbage in padded slots never reaches the real ones
    out = enc(_with_pos(batch, pos)).latents
    assert torch.isfinite(out).all() and (out[0, -1] == 0).all()
    torch.testing.assert_close(out, ref)
    pos[~mask] = 1e6
    torch.testing.assert_close(enc(_with_pos(batch, pos)).latents, ref)
    if not train:  # eval: every context is encoded independently of the others
        row = _batch(batch_size=1, n_context=1)
        ctx = type(row.context)(
            **{
                **vars(row.context),
                "pc_pos": batch.context.pc_pos[1:2, 1:2],
                "pc_type": batch.context.pc_type[1:2, 1:2],
            }
        )
        alone = enc(type(row)(**{**vars(row), "context": ctx})).latents
        torch.testing.assert_close(alone[0, 0], ref[1, 1])


def test_all_padded_gives_zeros():
    enc, batch = _encoder(), _batch()
    batch.context.mask[:] = False
    out = enc(batch).latents
    assert out.shape == (2, 3, SPEC.latent_dim) and (out == 0).all()


def test_frame_stride_and_points_per_frame():
    spec = ModelSpec(dim=2, n_params=2, n_frames=8, n_observed=8, n_points=32, latent_dim=16)
    batch = _batch(spec)
    enc = _encoder(spec, frame_stride=2)  # 8 -> 4 frames
    strided = _encoder(spec)
    ctx = batch.context
    sub = type(ctx)(
        **{
            **vars(ctx),
            "pc_pos": ctx.pc_pos[:, :, ::2],
            "pc_type": ctx.pc_type[:, :, ::2],
            "pc_time": ctx.pc_time[:, :, ::2],
        }
    )
    enc.eval()
    strided.eval()
    got = enc(batch).latents
    torch.testing.assert_close(got, strided(type(batch)(**{**vars(batch), "context": sub})).latents)
    small = _encoder(spec, frame_stride=2, points_per_frame=16)
    seen = []
    small.layers[0].register_forward_hook(lambda m, i, o: seen.append(i[0].shape))
    out = small(batch).latents
    assert seen == [torch.Size([5, 4, 16, 2])]
    assert out.shape == (2, 3, spec.latent_dim) and torch.isfinite(out).all()


def test_config_errors():
    with pytest.raises(ConfigError):
        PstnetEncoder(ModelSpec(2, 2, 8, 3, 32, 16))  # 3 frames: too few for the layers
    with pytest.raises(ConfigError):
        PstnetEncoder(SPEC, frame_stride=2)  # 6 -> 3 frames
    with pytest.raises(ConfigError):
        PstnetEncoder(SPEC, empty_neighbourhood="nope")
    with pytest.raises(ConfigError):
        PstnetEncoder(ModelSpec(2, 2, 8, 6, 32, 0))
    PstnetEncoder(ModelSpec(2, 2, 8, 4, 32, 16))  # the generic plugin tests use K = 4


def test_auto_radius_follows_the_point_spacing():
    import dataclasses

    spaced = dataclasses.replace(SPEC, point_spacing=0.02)
    enc = PstnetEncoder(spaced, radius="auto", radius_per_spacing=2.0, points_per_frame=12, **SMALL)
    # a 2D scene observes curves: 48 -> 12 points spreads them 4x
    assert enc.radius == pytest.approx(2.0 * 0.02 * 4)
    assert enc.layers[0].radius == pytest.approx(enc.radius)
    sheet = dataclasses.replace(SPEC3, point_spacing=0.02)
    enc3 = PstnetEncoder(sheet, radius="auto", points_per_frame=10, **SMALL)
    assert enc3.radius == pytest.approx(2.0 * 0.02 * 2)  # surfaces: 40 -> 10 points, 2x
    assert PstnetEncoder(spaced, radius=0.1, **SMALL).radius == 0.1  # a number is kept
    with pytest.raises(ConfigError, match="point spacing"):
        PstnetEncoder(SPEC, radius="auto", **SMALL)  # no spacing in the spec
    with pytest.raises(ConfigError, match="radius"):
        PstnetEncoder(spaced, radius="wide", **SMALL)


@pytest.mark.parametrize("spec", [SPEC, SPEC3], ids=["2d", "3d"])
def test_position_features_break_translation_invariance(spec):
    batch = _batch(spec)
    moved = _with_pos(batch, batch.context.pc_pos + 1.0)
    real = batch.context.mask

    def change(enc: PstnetEncoder) -> torch.Tensor:
        """Per real context: the largest latent change under the shift."""
        return (enc(moved).latents - enc(batch).latents)[real].abs().amax(dim=-1)

    plain = _encoder(spec).eval()
    placed = _encoder(spec, position_features=True).eval()
    assert placed.layers[0].in_dim == 2 + spec.dim
    # offsets only: the same latent wherever the object is, up to rounding
    assert change(plain).max() < 1e-5
    # absolute coordinates: every real context moves, far above the rounding
    assert change(placed).min() > 20 * max(change(plain).max(), 1e-6)
    out = placed(moved).latents
    assert (out[~real] == 0).all()
    out.square().sum().backward()
    assert all(p.grad is not None for p in placed.layers[0].parameters())
