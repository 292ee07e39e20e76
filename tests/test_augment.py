"""Training-time point-cloud augmentation: noise, cut-out, sporadic points; config switch."""

import torch
from hydra import compose, initialize_config_dir

from peach.data.augment import Augment
from peach.data.random_batch import random_task_batch
from peach.interfaces import ModelSpec
from peach.paths import conf_dir

SPEC = ModelSpec(dim=2, n_params=1, n_frames=8, n_observed=4, n_points=64, latent_dim=8)
QUIET = {"noise_std": (1e-12, 1e-12), "dropout_prob": 0.0, "sporadic_fraction": 0.0}


def _ctx():
    return random_task_batch(SPEC, batch_size=2, n_context=3).context


def test_disabled_is_identity():
    ctx = _ctx()
    assert Augment(enabled=False)(ctx) is ctx


def test_noise_scale_within_bounds():
    torch.manual_seed(0)
    ctx = _ctx()
    out = Augment(**{**QUIET, "noise_std": (1e-3, 1e-2)})(ctx)
    std = (out.pc_pos - ctx.pc_pos).flatten(2).std(-1)  # per context
    assert out.pc_pos.shape == ctx.pc_pos.shape
    assert (std > 0.5e-3).all() and (std < 2e-2).all()


def test_cutout_replaces_a_region_with_surviving_points():
    torch.manual_seed(1)
    ctx = _ctx()
    out = Augment(**{**QUIET, "dropout_prob": 1.0, "dropout_radius": (0.8, 0.8)})(ctx)
    B, C, K, P, D = ctx.pc_pos.shape
    src, dst = ctx.pc_pos.reshape(-1, P, D), out.pc_pos.reshape(-1, P, D)
    removed = 0
    for f in range(src.shape[0]):  # every output point is one of the frame's input points
        d = torch.cdist(dst[f], src[f], compute_mode="donot_use_mm_for_euclid_dist")
        assert (d.min(1).values < 1e-5).all()
        removed += P - len(torch.unique(d.argmin(1)))
    assert removed > 0
    assert set(out.pc_type.unique().tolist()) <= {0, 1}


def test_sporadic_points_lie_in_the_box_and_are_objects():
    torch.manual_seed(2)
    ctx = _ctx()
    out = Augment(**{**QUIET, "sporadic_fraction": 1.0})(ctx)
    lo = ctx.pc_pos.flatten(2, 3).amin(2)[:, :, None, None]
    hi = ctx.pc_pos.flatten(2, 3).amax(2)[:, :, None, None]
    assert ((out.pc_pos >= lo - 1e-6) & (out.pc_pos <= hi + 1e-6)).all()
    assert (out.pc_type == 0).all()
    assert not torch.allclose(out.pc_pos, ctx.pc_pos)


def test_config_switch_and_point_encoders_only():
    from peach.training.module import PeachModule
    from peach.training.run import model_config

    def module(*overrides):
        with initialize_config_dir(str(conf_dir()), version_base="1.3"):
            cfg = compose("train", overrides=["preset=tiny", *overrides])
        return PeachModule(
            model_config(cfg),
            SPEC.__dict__,
            {"pos_mean": [0, 0], "pos_scale": 1.0, "param_min": [0], "param_max": [1]},
            {"lr": 1e-3, "weight_decay": 0.0, "max_steps": 1},
            augment=dict(cfg.augment),
        )

    assert module().augment.enabled  # on by default for the point-cloud encoder
    assert not module("augment=none").augment.enabled
    assert not module("method=no_context").augment.enabled
