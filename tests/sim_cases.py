"""Shared cases for the simulator tests: a small spec, a target with a rigid body and mixed
edge types, and a latent."""

from dataclasses import replace

import torch

from peach.data.batch import TargetBatch
from peach.data.random_batch import random_task_batch
from peach.interfaces.spec import ModelSpec

LATENT = 8


def make_spec(has_load: bool = False, n_frames: int = 8) -> ModelSpec:
    return ModelSpec(
        dim=2,
        n_params=2,
        n_frames=n_frames,
        n_observed=2,
        n_points=8,
        latent_dim=LATENT,
        has_load=has_load,
    )


def make_target(spec: ModelSpec, seed: int = 0, n_nodes: int = 20) -> TargetBatch:
    """random_task_batch's target with a rigid body (nodes 10-13) and mixed edge types."""
    target = random_task_batch(spec, batch_size=2, n_nodes=n_nodes, seed=seed).target
    g = torch.Generator().manual_seed(seed + 1)
    node_type = target.node_type.clone()
    node_type[:, 10:14] = 3
    edge_type = (torch.rand(target.edge_type.shape, generator=g) < 0.3).long()
    return replace(target, node_type=node_type, edge_type=edge_type)


def latent_for(batch_size: int = 2, seed: int = 0) -> torch.Tensor:
    return torch.randn(batch_size, LATENT, generator=torch.Generator().manual_seed(seed + 7))


def check_gradients_reach_every_parameter_and_the_latent(sim, spec: ModelSpec) -> None:
    """``training_loss`` gives every parameter and the latent a finite, non-zero gradient."""
    target = make_target(spec)
    latent = latent_for().requires_grad_(True)
    sim.training_loss(target, latent).backward()
    for name, p in sim.named_parameters():
        assert p.grad is not None, name
        assert torch.isfinite(p.grad).all(), name
        assert p.grad.abs().sum() > 0, name
    assert latent.grad is not None and latent.grad.abs().sum() > 0
