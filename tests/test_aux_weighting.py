"""The aux losses' weighting: ``aux.weight`` on every scale, and the start step and ramp."""

import pytest
import torch
from hydra import compose, initialize_config_dir

from peach.data.random_batch import random_task_batch
from peach.interfaces import ModelSpec
from peach.paths import conf_dir
from peach.training.module import PeachModule
from peach.training.run import model_config

SPEC = ModelSpec(dim=2, n_params=1, n_frames=8, n_observed=4, n_points=64, latent_dim=8)
STATS = {"pos_mean": [0, 0], "pos_scale": 1.0, "param_min": [0], "param_max": [1]}


def test_aux_weight_rescales_every_aux_loss():
    """``aux.weight`` multiplies each aux loss's own scale; aux=none stays empty."""
    from peach.training.run import model_config

    with initialize_config_dir(config_dir=str(conf_dir()), version_base=None):
        base = model_config(compose("train", overrides=["preset=tiny", "aux=both"]))["aux"]
        half = compose("train", overrides=["preset=tiny", "aux=both", "aux.weight=0.5"])
        none = compose("train", overrides=["preset=tiny", "aux=none", "aux.weight=0.5"])
        scaled = model_config(half)["aux"]
        assert model_config(none)["aux"] == {}
    assert set(scaled) == set(base) == {"param", "sdf"}
    for name in base:
        assert scaled[name]["scale"] == 0.5 * base[name]["scale"]
        assert {k: v for k, v in scaled[name].items() if k != "scale"} == {
            k: v for k, v in base[name].items() if k != "scale"
        }


def _module(start: int, ramp: int) -> PeachModule:
    with initialize_config_dir(config_dir=str(conf_dir()), version_base=None):
        cfg = compose("train", overrides=["preset=tiny", "aux=param", "augment=none"])
    optim = {"lr": 1e-3, "weight_decay": 0.0, "max_steps": 10}
    optim.update(aux_start_step=start, aux_ramp_steps=ramp)
    return PeachModule(model_config(cfg), SPEC.__dict__, STATS, optim)


def test_aux_factor_starts_late_and_ramps():
    m = _module(start=100, ramp=50)
    assert [m.aux_factor(s) for s in (0, 99)] == [0.0, 0.0]
    assert m.aux_factor(100) == pytest.approx(1 / 50)
    assert m.aux_factor(124) == pytest.approx(0.5)
    assert [m.aux_factor(s) for s in (149, 10_000)] == [1.0, 1.0]
    assert _module(start=0, ramp=0).aux_factor(0) == 1.0  # the default: always on


def test_aux_factor_zero_leaves_the_encoder_only_the_simulator_gradient():
    torch.manual_seed(0)
    m = _module(start=0, ramp=0)
    batch = random_task_batch(SPEC, batch_size=2, n_context=3)

    def encoder_grad(factor: float) -> torch.Tensor:
        m.zero_grad()
        losses = m.losses(batch, aux_factor=factor)
        losses["total"].backward()
        return torch.cat([p.grad.flatten() for p in m.encoder.parameters() if p.grad is not None])

    off = encoder_grad(0.0)
    # the heads still get a (zero) gradient: data-parallel runs need every parameter used
    assert all(p.grad is not None and not p.grad.any() for p in m.aux.parameters())
    on = encoder_grad(1.0)
    m.zero_grad()
    m.losses(batch)["sim"].backward()
    sim_only = torch.cat([p.grad.flatten() for p in m.encoder.parameters() if p.grad is not None])
    torch.testing.assert_close(off, sim_only)
    assert not torch.allclose(on, sim_only)  # the parameter head does pull on the encoder
