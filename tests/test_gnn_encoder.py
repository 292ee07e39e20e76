"""GNN baseline encoder: spatio-temporal graph against a brute-force reference, shapes,
gradients, point-order invariance and masking of padded contexts.

The generic contract (build, forward, backward, save/load) is in tests/test_plugins.py.
"""

from __future__ import annotations

import pytest
import torch

from peach.data.batch import TaskBatch
from peach.data.random_batch import random_task_batch
from peach.errors import ConfigError, DataError
from peach.interfaces.spec import ModelSpec
from peach_plugins.aux_losses.sdf_loss import SdfLoss
from peach_plugins.encoders.gnn_encoder import (
    GnnEncoder,
    build_space_time_edges,
    knn_excluding_self,
)
from peach_plugins.encoders.peach_encoder.patches import batched_gather, farthest_point_sample

SPEC = ModelSpec(dim=2, n_params=3, n_frames=10, n_observed=5, n_points=40, latent_dim=16)
# centre_ratio None: every test below sees exactly n_centres centres a frame
SMALL = dict(
    n_centres=10,
    patch_size=6,
    token_dim=8,
    pointnet_hidden=(16,),
    n_layers=2,
    width=16,
    centre_ratio=None,
)


def _batch(seed: int = 0, spec: ModelSpec = SPEC, **kw) -> TaskBatch:
    kw = {"batch_size": 2, "n_context": 3, "n_nodes": 6, "n_queries": 4, **kw}
    return random_task_batch(spec, seed=seed, **kw)  # context (0, 2) is padding


def _encoder(seed: int = 0, spec: ModelSpec = SPEC, **kw) -> GnnEncoder:
    torch.manual_seed(seed)
    return GnnEncoder(spec, **{**SMALL, **kw})


def _with_context(batch: TaskBatch, **fields) -> TaskBatch:
    ctx = type(batch.context)(**{**vars(batch.context), **fields})
    return type(batch)(**{**vars(batch), "context": ctx})


# ---------------------------------------------------------------- graph construction


def _brute_force_edges(centres: torch.Tensor, within_k: int, temporal_k) -> set:
    """Python loops over every node: sorted distance lists, both directions of every relation."""
    g_n, k_n, m_n, _ = centres.shape
    edges = set()

    def node(g, f, m):
        return (g * k_n + f) * m_n + m

    for g in range(g_n):
        for f in range(k_n):
            for i in range(m_n):
                c = centres[g, f, i]
                targets = [(0, within_k)] + [(o, kt) for o, kt in enumerate(temporal_k, 1)]
                for o, kt in targets:
                    if f + o >= k_n:
                        continue
                    dist = [
                        (float((centres[g, f + o, j] - c).norm()), j)
                        for j in range(m_n)
                        if o > 0 or j != i
                    ]
                    for _, j in sorted(dist)[:kt]:
                        a, b = node(g, f, i), node(g, f + o, j)
                        edges |= {(a, b), (b, a)}
    return edges


@pytest.mark.parametrize(
    "shape,within_k,temporal_k",
    [((2, 5, 9, 2), 4, (2, 1)), ((1, 4, 7, 3), 3, (3,)), ((3, 2, 6, 2), 4, (2, 1, 1))],
)
def test_graph_matches_brute_force(shape, within_k, temporal_k):
    centres = torch.rand(*shape, generator=torch.Generator().manual_seed(sum(shape)))
    src, dst = build_space_time_edges(centres, within_k, temporal_k)
    got = list(zip(src.tolist(), dst.tolist(), strict=True))
    assert len(got) == len(set(got)), "duplicate edges"
    assert all(a != b for a, b in got), "self loops"
    assert set(got) == _brute_force_edges(centres, within_k, temporal_k)
    keys = src * centres[..., 0].numel() + dst
    assert bool((keys[1:] > keys[:-1]).all()), "edges not sorted by (src, dst)"


def test_graph_per_relation_and_edge_cases():
    g = torch.Generator().manual_seed(3)
    centres = torch.rand(2, 4, 8, 2, generator=g)
    n = centres[..., 0].numel()
    # within-frame only: every node has its 4 nearest others (plus reverse edges)
    src, dst = build_space_time_edges(centres, 4, ())
    assert set(zip(src.tolist(), dst.tolist(), strict=True)) == _brute_force_edges(centres, 4, ())
    assert bool(((src // 8) == (dst // 8)).all())  # same frame
    # next-frame 2-NN only
    src, dst = build_space_time_edges(centres, 0, (2,))
    assert bool(((src // 8 - dst // 8).abs() == 1).all())
    assert torch.bincount(src[dst // 8 > src // 8], minlength=n).view(2, 4, 8)[:, :3].eq(2).all()
    # next-next-frame 1-NN only
    src, dst = build_space_time_edges(centres, 0, (0, 1))
    assert bool(((src // 8 - dst // 8).abs() == 2).all())
    # a single frame, a single centre: nothing to connect; fewer centres than k: all of them
    assert build_space_time_edges(centres[:, :1], 0, (2, 1))[0].numel() == 0
    assert build_space_time_edges(centres[:, :, :1], 4, ())[0].numel() == 0
    src, _ = build_space_time_edges(centres[:, :, :3], 4, ())
    assert src.numel() == 2 * 4 * 3 * 2  # complete graph on 3 nodes per frame


def test_knn_excluding_self_with_duplicates():
    pts = torch.tensor([[[0.0, 0.0], [0.0, 0.0], [0.0, 0.0], [1.0, 0.0], [3.0, 0.0]]])
    idx = knn_excluding_self(pts, 2)
    for i in range(5):
        assert i not in idx[0, i].tolist()
    assert sorted(idx[0, 0].tolist()) == [1, 2]
    assert set(idx[0, 3].tolist()) <= {0, 1, 2}  # the duplicates at distance 1, not 4 at 2
    assert idx[0, 4, 0].item() == 3
    assert knn_excluding_self(pts, 10).shape == (1, 5, 4)


# ---------------------------------------------------------------- encoder


def test_defaults_and_parameter_count():
    spec = ModelSpec(dim=2, n_params=2, n_frames=8, n_observed=4, n_points=64, latent_dim=64)
    enc = GnnEncoder(spec)
    assert enc.consumes == "points" and enc.provides_latent
    assert (enc.n_centres, enc.patch_size, enc.token_dim, enc.width) == (52, 16, 32, 128)
    assert (enc.within_k, enc.temporal_k, len(enc.blocks)) == (4, (2, 1), 5)
    assert sum(p.numel() for p in enc.parameters()) == 700_896


@pytest.mark.parametrize("stride", [1, 2])
def test_shapes(stride):
    enc, batch = _encoder(frame_stride=stride), _batch()
    out = enc(batch)
    k = -(-SPEC.n_observed // stride)
    m = enc.n_tokens(SPEC.n_observed, SPEC.n_points)
    assert m == k * SMALL["n_centres"]
    assert out.latents.shape == (2, 3, SPEC.latent_dim)
    assert out.tokens.shape == (2, 3, m, enc.token_dim)
    assert out.token_pos.shape == (2, 3, m, SPEC.dim + 1)
    assert torch.isfinite(out.latents).all()
    # token times are the (strided) frame times in the space-time scaling
    t = out.token_pos[1, 0, :, -1].view(k, -1)
    expected = batch.context.pc_time[1, 0, ::stride] * enc.tau
    torch.testing.assert_close(t, expected[:, None].expand_as(t))


def test_fewer_points_than_centres_and_node_tokens():
    spec = ModelSpec(dim=3, n_params=1, n_frames=4, n_observed=3, n_points=7, latent_dim=8)
    enc = _encoder(spec=spec, token_source="node")
    out = enc(_batch(spec=spec))
    assert out.tokens.shape == (2, 3, 3 * 7, SMALL["width"]) and enc.token_dim == SMALL["width"]
    assert torch.isfinite(out.latents).all()
    one = _encoder(spec=spec, n_centres=1)  # one node per frame: temporal edges only
    assert torch.isfinite(one(_batch(spec=spec)).latents).all()


@pytest.mark.parametrize(
    "points, ratio, per_frame", [(None, None, 10), (20, None, 10), (20, 0.1, 2), (None, 0.1, 4)]
)
def test_cpu_clouds_and_centre_ratio(points, ratio, per_frame):
    """``points_per_frame`` subsamples each frame as PEACH's encoder does; ``centre_ratio``
    takes ceil(ratio * points) centres, capped at ``n_centres``."""
    enc, batch = _encoder(points_per_frame=points, centre_ratio=ratio), _batch()
    out = enc(batch)
    m = enc.n_tokens(SPEC.n_observed, SPEC.n_points)
    assert m == SPEC.n_observed * per_frame
    assert out.tokens.shape == (2, 3, m, enc.token_dim)
    assert torch.isfinite(out.latents).all()
    if points is not None:  # every centre is one of the points kept by the same FPS as PEACH's
        frames = batch.context.pc_pos[1, 1]  # [K, P, D]
        pool = batched_gather(frames, farthest_point_sample(frames, points))
        centres = out.token_pos[1, 1, :, :-1].view(SPEC.n_observed, per_frame, -1)
        dist = torch.cdist(centres.double(), pool.double()).amin(-1)
        assert dist.max() < 1e-5


def test_paper_centre_count_under_the_ratio():
    """The paper's 52 centres of 512 (and 1,024) points survive the CPU rule."""
    for p in (512, 1024):
        assert GnnEncoder(SPEC).n_centres_per_frame(p) == 52
    assert GnnEncoder(SPEC).n_centres_per_frame(64) == 7
    assert GnnEncoder(SPEC).n_centres_per_frame(70) == 7  # 0.1 * 70 is 7.000000000000001


@pytest.mark.parametrize("position_encoding", [None, "fourier"])
def test_gradients_reach_every_parameter(position_encoding):
    enc = _encoder(frame_stride=2, position_encoding=position_encoding)
    enc(_batch()).latents.square().sum().backward()
    missing = [n for n, p in enc.named_parameters() if p.grad is None or not p.grad.abs().sum()]
    assert not missing, f"no gradient reached {missing}"


@pytest.mark.parametrize("position_encoding", [None, "fourier"])
def test_point_order_invariance(position_encoding):
    enc, batch = _encoder(position_encoding=position_encoding).eval(), _batch(seed=1)
    ctx = batch.context
    b, c, k, p, _ = ctx.pc_pos.shape
    perm = torch.rand(b, c, k, p, generator=torch.Generator().manual_seed(5)).argsort(dim=-1)
    permuted = _with_context(
        batch,
        pc_pos=ctx.pc_pos.gather(3, perm[..., None].expand_as(ctx.pc_pos)),
        pc_type=ctx.pc_type.gather(3, perm),
    )
    with torch.no_grad():
        a, z = enc(batch), enc(permuted)
    torch.testing.assert_close(a.latents, z.latents, atol=1e-5, rtol=1e-5)
    torch.testing.assert_close(a.token_pos, z.token_pos)


def test_position_encoding_sees_where_the_object_is():
    """By default the graph sees positions only as differences: shifting every context point
    by one vector changes no latent. With ``position_encoding="fourier"`` it does."""
    batch = _batch(seed=3)
    ctx = batch.context
    shift = torch.tensor([0.3, -0.2])
    moved = _with_context(batch, pc_pos=ctx.pc_pos + shift * ctx.mask[..., None, None, None])
    with torch.no_grad():
        plain = _encoder().eval()
        torch.testing.assert_close(plain(batch).latents, plain(moved).latents, atol=1e-5, rtol=1e-4)
        placed = _encoder(position_encoding="fourier").eval()
        a, z = placed(batch).latents, placed(moved).latents
    real = ctx.mask
    assert (a[real] - z[real]).abs().amax(dim=-1).min() > 1e-4
    assert GnnEncoder(SPEC, **SMALL, position_encoding="fourier").node_encoder[0].in_features == (
        GnnEncoder(SPEC, **SMALL).node_encoder[0].in_features + SPEC.dim * 2 * 8
    )


def test_padded_contexts_change_nothing():
    enc, batch = _encoder(), _batch(seed=2)
    mask = batch.context.mask
    assert not bool(mask[0, 2]) and bool(mask[1].all())
    out = enc(batch)
    assert not out.latents[0, 2].any() and not out.tokens[0, 2].any()
    assert not out.token_pos[0, 2].any()
    # garbage (NaN, other types) in the padded context: real contexts unchanged, still zeros
    pos, typ = batch.context.pc_pos.clone(), batch.context.pc_type.clone()
    pos[0, 2], typ[0, 2] = float("nan"), 1
    noisy = enc(_with_context(batch, pc_pos=pos, pc_type=typ))
    torch.testing.assert_close(noisy.latents, out.latents)
    torch.testing.assert_close(noisy.tokens, out.tokens)
    # each real context is encoded independently of the others in the batch
    alone_mask = torch.zeros_like(mask)
    alone_mask[1, 1] = True
    alone = enc(_with_context(batch, mask=alone_mask))
    torch.testing.assert_close(alone.latents[1, 1], out.latents[1, 1], atol=1e-6, rtol=1e-5)
    assert not alone.latents[0].any() and not alone.latents[1, 0].any()
    # no real context at all
    none = enc(_with_context(batch, mask=torch.zeros_like(mask)))
    assert none.latents.shape == out.latents.shape and not none.latents.any()
    # padded rows get no gradient contribution and yield no NaN in the gradients
    noisy.latents.square().sum().backward()
    assert all(torch.isfinite(p.grad).all() for p in enc.parameters() if p.grad is not None)


def test_sdf_aux_loss_on_gnn_tokens():
    enc, batch = _encoder(), _batch()
    aux = SdfLoss(SPEC, latent_dim=SPEC.latent_dim, tau=enc.tau, token_dim=enc.token_dim)
    out = enc(batch)
    loss = aux(out, out.latents.mean(1), batch)
    assert loss.ndim == 0 and torch.isfinite(loss)
    loss.backward()
    assert all(p.grad is not None for p in enc.pointnet.parameters())


def test_bad_config_and_data():
    with pytest.raises(ConfigError):
        GnnEncoder(SPEC, width=30, n_heads=4)
    with pytest.raises(ConfigError):
        GnnEncoder(SPEC, frame_stride=0)
    with pytest.raises(ConfigError):
        GnnEncoder(SPEC, activation="nope")
    with pytest.raises(ConfigError):
        GnnEncoder(SPEC, token_source="transformer")
    with pytest.raises(ConfigError, match="centre_ratio"):
        GnnEncoder(SPEC, centre_ratio=0.0)
    with pytest.raises(ConfigError, match="points_per_frame"):
        GnnEncoder(SPEC, points_per_frame=0)
    with pytest.raises(ConfigError, match="position_encoding"):
        GnnEncoder(SPEC, position_encoding="absolute")
    with pytest.raises(ConfigError, match="space_lambda"):
        GnnEncoder(SPEC, position_encoding="fourier", space_lambda_min=0.0)
    with pytest.raises(ConfigError):
        GnnEncoder(ModelSpec(dim=2, n_params=1, n_frames=4, n_observed=2, n_points=8, latent_dim=0))
    batch = _batch()
    bad = _with_context(batch, pc_pos=batch.context.pc_pos[..., :1])
    with pytest.raises(DataError):
        _encoder()(bad)
