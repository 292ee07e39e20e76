"""Read a run's ``qualitative.npz`` (one test rollout) for the report's qualitative panel.

``qualitative.npz`` (written by ``peach.training.run``, see docs/training.md) holds, in world
units: ``truth`` and ``pred`` [T, N, D], ``cells`` [F, 3], ``node_type`` [N], context clouds
``context_pc`` [C', K, P, D] and ``context_pc_type`` [C', K, P] (C' = 1: the first context
trajectory; files of older versions hold all C), ``context_frames`` [K], the ``task``
and ``target`` indices and, when present, ``n_context`` (C), ``pos_mean`` [D] /
``pos_scale`` (the position normalisation) and ``consumes`` (what the encoder reads).
"""

from __future__ import annotations

import math
import zipfile
from dataclasses import dataclass
from pathlib import Path

import numpy as np

REQUIRED = (
    "truth",
    "pred",
    "cells",
    "node_type",
    "context_pc",
    "context_pc_type",
    "context_frames",
    "task",
    "target",
)
OPTIONAL = ("n_context", "pos_mean", "pos_scale", "consumes")
N_FRAMES = 6  # columns of mesh frames in the panel


@dataclass(frozen=True)
class Qualitative:
    truth: np.ndarray  # [T, N, D] world units
    pred: np.ndarray  # [T, N, D] world units
    cells: np.ndarray  # [F, 3]
    node_type: np.ndarray  # [N]
    context_pc: np.ndarray  # [C', K, P, D]
    context_pc_type: np.ndarray  # [C', K, P]
    context_frames: np.ndarray  # [K]
    task: int
    target: int
    pos_scale: float | None = None  # world units per normalised unit
    consumes: str | None = None
    context_size: int | None = None  # C, where the file says (else the clouds stored)

    @property
    def dim(self) -> int:
        return int(self.truth.shape[-1])

    @property
    def n_frames(self) -> int:
        return int(self.truth.shape[0])

    @property
    def n_context(self) -> int:
        return self.context_size or int(self.context_pc.shape[0])

    @property
    def predicted(self) -> np.ndarray:
        """[N] bool: the nodes a simulator predicts (free and rigid-body nodes)."""
        return (self.node_type == 0) | (self.node_type == 3)

    def same_trajectory(self, other: Qualitative) -> bool:
        """Whether ``other`` holds the same test trajectory (so one ground truth serves)."""
        return (
            (self.task, self.target) == (other.task, other.target)
            and self.truth.shape == other.truth.shape
            and np.allclose(self.truth, other.truth, rtol=1e-5, atol=1e-6)
        )


def load_qualitative(path: Path) -> Qualitative | str:
    """The arrays of ``path``, or why they cannot be used (a sentence)."""
    try:
        if not zipfile.is_zipfile(path):
            return "not an .npz archive"
        with np.load(path, allow_pickle=False) as z:
            missing = [k for k in REQUIRED if k not in z.files]
            if missing:
                return "missing arrays: " + ", ".join(missing)
            a = {}
            for k in (*REQUIRED, *OPTIONAL):
                if k not in z.files:
                    continue
                try:
                    a[k] = np.asarray(z[k])
                except ValueError as exc:
                    if "pickle" in str(exc):  # object arrays are not read (no unpickling)
                        return f"{k} is stored as Python objects, not as a plain array"
                    raise
    except (OSError, ValueError, EOFError, zipfile.BadZipFile) as exc:
        return f"unreadable ({type(exc).__name__}: {exc})"
    truth, pred = a["truth"], a["pred"]
    if truth.ndim != 3 or truth.shape[-1] not in (2, 3) or truth.shape[0] < 1:
        return f"truth has shape {truth.shape}, not [T, N, D] with D = 2 or 3"
    T, N, D = truth.shape
    if pred.shape != truth.shape:
        return f"pred has shape {pred.shape}, truth {truth.shape}"
    cells, node_type = a["cells"], a["node_type"].reshape(-1)
    if cells.ndim != 2 or cells.shape[1] != 3:
        return f"cells has shape {cells.shape}, not [F, 3]"
    if node_type.shape != (N,):
        return f"node_type has {node_type.size} entries, the mesh {N} nodes"
    pc, pc_type = a["context_pc"], a["context_pc_type"]
    if pc.ndim != 4 or pc.shape[-1] != D or pc.shape[0] < 1 or pc.shape[1] < 1:
        return f"context_pc has shape {pc.shape}, not [C, K, P, {D}]"
    if pc_type.shape != pc.shape[:3]:
        return f"context_pc_type has shape {pc_type.shape}, not {pc.shape[:3]} (of context_pc)"
    try:
        truth, pred, pc = (x.astype(float) for x in (truth, pred, pc))
        cells, node_type, pc_type = (x.astype(np.int64) for x in (cells, node_type, pc_type))
        frames = a["context_frames"].reshape(-1).astype(np.int64)
        task, target = int(a["task"].reshape(-1)[0]), int(a["target"].reshape(-1)[0])
    except (TypeError, ValueError, IndexError):
        return "arrays must be numeric (indices integer)"
    if cells.size and (cells.min() < 0 or cells.max() >= N):
        return f"cells index nodes outside 0..{N - 1}"
    if not np.isfinite(truth).all() or not np.isfinite(pc).all():
        return "truth or context_pc hold non-finite values"
    scale = None
    if "pos_scale" in a and a["pos_scale"].size == 1:
        try:
            scale = float(a["pos_scale"].reshape(-1)[0])
        except (TypeError, ValueError):
            scale = None
        if scale is not None and not (math.isfinite(scale) and scale > 0):
            scale = None
    consumes = str(a["consumes"].reshape(-1)[0]) if a.get("consumes") is not None else None
    n_ctx = None
    if "n_context" in a:
        try:
            n_ctx = int(a["n_context"].reshape(-1)[0])
        except (TypeError, ValueError, IndexError):
            return "n_context must be one integer"
        if n_ctx < pc.shape[0]:
            return f"n_context is {n_ctx}, fewer than the {pc.shape[0]} context clouds stored"
    return Qualitative(
        truth, pred, cells, node_type, pc, pc_type, frames, task, target, scale, consumes, n_ctx
    )


def frame_indices(n_frames: int, n: int = N_FRAMES) -> list[int]:
    """``n`` frames spread over a trajectory of ``n_frames``: 0, (T-1)/5, ..., T-1 rounded
    (each once, so a short trajectory gives fewer)."""
    return sorted({int(round(x)) for x in np.linspace(0, n_frames - 1, n)})


def frame_mse(q: Qualitative, frames) -> np.ndarray:
    """[len(frames)] MSE of ``pred`` at each frame over the predicted nodes and the D axes,
    in normalised units (world units / ``pos_scale``, as in metrics.json) when the scale is
    known, else in world units squared. NaN where the prediction is not finite."""
    m = q.predicted
    if not m.any():
        return np.zeros(len(frames))
    f = list(frames)
    err = (q.pred[f][:, m] - q.truth[f][:, m]) ** 2  # [frames, n, D]
    mse = err.mean(axis=(1, 2))
    if q.pos_scale:
        mse = mse / q.pos_scale**2
    return np.where(np.isfinite(mse), mse, np.nan)


def rollout_mse(q: Qualitative) -> float:
    """Full-rollout MSE of this one sample (frames 1..T-1), units as :func:`frame_mse`."""
    if q.n_frames < 2:
        return math.nan
    return float(np.mean(frame_mse(q, range(1, q.n_frames))))
