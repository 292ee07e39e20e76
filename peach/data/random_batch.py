"""Structurally valid random batches, for unit tests of plugins (ours and third parties')."""

from __future__ import annotations

import torch

from peach.data.batch import ContextBatch, TargetBatch, TaskBatch
from peach.interfaces.spec import ModelSpec


def random_task_batch(
    spec: ModelSpec,
    batch_size: int = 2,
    n_context: int = 3,
    n_nodes: int = 20,
    n_queries: int = 16,
    seed: int = 0,
) -> TaskBatch:
    """A batch with the shapes of ``peach.data.batch``; the last context of row 0 is padding.

    Nodes 0-1 are clamped, node 2 is a scripted collider node; the graph is a ring plus chords.
    """
    g = torch.Generator().manual_seed(seed)
    B, C, K, P, D, T, N = (
        batch_size,
        n_context,
        spec.n_observed,
        spec.n_points,
        spec.dim,
        spec.n_frames,
        n_nodes,
    )
    mask = torch.ones(B, C, dtype=torch.bool)
    if C > 1:
        mask[0, -1] = False
    ctx = ContextBatch(
        pc_pos=torch.randn(B, C, K, P, D, generator=g),
        pc_type=(torch.rand(B, C, K, P, generator=g) < 0.2).long(),
        pc_time=torch.linspace(0, 1, K).expand(B, C, K).clone(),
        mask=mask,
        sdf_query=torch.randn(B, C, K, n_queries, D, generator=g),
        sdf_value=torch.randn(B, C, K, n_queries, generator=g) * 0.1,
        mesh_pos=torch.randn(B, C, T, N, D, generator=g),
        mesh_node_mask=torch.ones(B, C, N, dtype=torch.bool),
    )
    ring = torch.arange(N)
    send = torch.cat([ring, (ring + 1) % N, ring, (ring + 3) % N])
    recv = torch.cat([(ring + 1) % N, ring, (ring + 3) % N, ring])
    E = send.numel()
    node_type = torch.zeros(B, N, dtype=torch.long)
    node_type[:, :2] = 1
    node_type[:, 2] = 2
    x0 = torch.randn(B, 1, N, D, generator=g)
    drift = torch.cumsum(0.01 * torch.randn(B, T, N, D, generator=g), dim=1)
    target = TargetBatch(
        mesh_pos=x0 + drift - drift[:, :1],
        node_type=node_type,
        node_mask=torch.ones(B, N, dtype=torch.bool),
        edges=torch.stack([send, recv]).expand(B, 2, E).clone(),
        edge_mask=torch.ones(B, E, dtype=torch.bool),
        edge_type=torch.zeros(B, E, dtype=torch.long),
        time=torch.linspace(0, 1, T),
        node_load=torch.randn(B, T, N, D, generator=g) if spec.has_load else None,
    )
    return TaskBatch(
        context=ctx,
        target=target,
        params=torch.rand(B, spec.n_params, generator=g) * 2 - 1,
        task_id=torch.arange(B),
    )
