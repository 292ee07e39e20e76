"""Shared by the cloud benchmarks: a scene's training split and its clouds as an encoder sees
them (every ``frame_stride``-th observed frame, FPS to ``points_per_frame`` points)."""

from __future__ import annotations

import argparse

import numpy as np
import torch

from peach.data.dataset import TaskStore
from peach.data.format import split_path
from peach.data.generate import build_scene
from peach.data.normalize import Stats, compute_stats
from peach.interfaces.scene import Scene
from peach_plugins.encoders.peach_encoder.patches import batched_gather
from peach_plugins.encoders.pstnet.pst_conv import fps


def add_cloud_args(ap: argparse.ArgumentParser) -> None:
    """The split (``--data-dir --scene --preset``) and the encoder's cloud size."""
    ap.add_argument("--data-dir", required=True)
    ap.add_argument("--scene", required=True)
    ap.add_argument("--preset", default="small")
    ap.add_argument("--frame-stride", type=int, default=4)
    ap.add_argument("--points-per-frame", type=int, default=64)


def open_train_split(a: argparse.Namespace) -> tuple[Scene, TaskStore, Stats]:
    """The scene, its training split and the normalisation statistics training would use."""
    scene = build_scene(a.scene)
    store = TaskStore(split_path(a.data_dir, a.scene, a.preset, "train"), cache=False)
    return scene, store, compute_stats(store, scene.log_params)


def encoder_cloud(
    pc_pos: np.ndarray, stats: Stats, frame_stride: int, points_per_frame: int
) -> tuple[torch.Tensor, torch.Tensor]:
    """Stored clouds ``[K, P, D]`` -> normalised encoder clouds ``[K', P', D]`` (float64) and
    the FPS indices ``[K', P']`` into the stored points."""
    pc = torch.from_numpy(stats.pos(pc_pos)[::frame_stride]).double()
    idx = fps(pc, points_per_frame)
    return batched_gather(pc, idx), idx
