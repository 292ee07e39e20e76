"""The template's own test: the encoder is found by name and honours the interface."""

import torch

from peach.data.random_batch import random_task_batch
from peach.interfaces import ModelSpec
from peach.registry import ENCODERS


def test_registered_and_shapes():
    spec = ModelSpec(dim=2, n_params=1, n_frames=8, n_observed=4, n_points=32, latent_dim=16)
    enc = ENCODERS.get("mean_points")(spec)
    out = enc(random_task_batch(spec, batch_size=2, n_context=3))
    assert out.latents.shape == (2, 3, 16)
    out.latents.sum().backward()
    assert all(p.grad is not None for p in enc.parameters())
    assert torch.isfinite(out.latents).all()
