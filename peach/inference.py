"""Use a trained model: encode observations once, simulate many initial states.

    model = peach.load("runs/.../checkpoints/best.ckpt")
    z = model.encode(contexts)                        # [d] latent, or None (No Context)
    traj = model.simulate(initial_states, z)           # [B, T, N, D], world units

Inputs and outputs are in world units (metres); the training split's normalisation, stored
in the checkpoint, is applied inside.  A context is a dict of arrays as one trajectory of the
dataset format holds them (``pc_pos`` [K, P, D], ``pc_frames`` [K], optional ``pc_type``
[K, P]); an initial state is a dict with ``mesh_pos`` ([N, D], or [T, N, D] where scripted
collider nodes (type 2) need their path), ``cells`` [F, 3], ``node_type`` [N] and, for scenes
with known loads, ``node_load`` [T, N, D].  ``peach.inference.contexts_from_file`` and
``states_from_file`` read them from a dataset file.
"""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass
from pathlib import Path

import numpy as np
import torch
import yaml
from torch import Tensor

from peach.data.dataset import (
    TaskStore,
    collate,
    collate_targets,
    context_sample,
    target_sample,
)
from peach.data.normalize import Stats
from peach.errors import DataError
from peach.interfaces import ModelSpec

Record = dict[str, np.ndarray]


@dataclass
class Model:
    """A trained ``PeachModule`` in evaluation mode, with what inference needs around it."""

    module: object  # PeachModule
    scene: str | None
    collider_radius: float
    checkpoint: Path
    compiled: bool = False  # rollouts through torch.compile (``load(..., compile=True)``)

    def __post_init__(self) -> None:
        self._rollout = self.module.simulator.rollout
        if self.compiled:
            from peach.compiled import compiled_rollout

            self._rollout = compiled_rollout(self.module.simulator)

    @property
    def spec(self) -> ModelSpec:
        return self.module.spec

    @property
    def stats(self) -> Stats:
        return Stats.from_dict(self.module.hparams["stats"])

    @property
    def consumes(self) -> str:
        return self.module.encoder.consumes

    # ---- encoding -----------------------------------------------------------------------
    @torch.no_grad()
    def encode(
        self, contexts: Sequence[Record], params: Sequence[float] | None = None
    ) -> Tensor | None:
        """The aggregated latent ``[d]`` of C context observations (None for No Context).

        ``params`` (world units, the scene's ``param_names`` order) feeds the Oracle, which
        reads the true parameters instead of observations."""
        if self.consumes == "none":
            return None
        if self.consumes == "mesh":
            raise DataError("encode: this model's encoder reads context meshes, not point clouds")
        if not contexts:
            raise DataError("encode: no context observations given")
        recs = [self._check_context(c, i) for i, c in enumerate(contexts)]
        sample = {
            "context": context_sample(recs, self.stats, self.spec.n_frames),
            "target": self._dummy_target(),
            "params": torch.from_numpy(
                self.stats.params(np.asarray(params, np.float64))
                if params is not None
                else np.zeros(self.spec.n_params, np.float32)
            ),
            "task_id": 0,
        }
        if self.consumes == "params" and params is None:
            raise DataError("encode: this model's encoder reads the true parameters: pass params=")
        _, latent = self.module.encode(collate([sample]))
        return None if latent is None else latent[0]

    def _check_context(self, c: Record, i: int) -> Record:
        if "pc_pos" not in c or "pc_frames" not in c:
            raise DataError(f"context {i}: needs 'pc_pos' [K, P, D] and 'pc_frames' [K]")
        pos = np.asarray(c["pc_pos"], np.float32)
        K, P, D = self.spec.n_observed, self.spec.n_points, self.spec.dim
        if pos.shape != (K, P, D):
            raise DataError(
                f"context {i}: pc_pos has shape {pos.shape}; this model was trained on "
                f"[{K}, {P}, {D}] (K observed frames, P points, D dims)"
            )
        frames = np.asarray(c["pc_frames"], np.int64)
        if frames.shape != (K,) or frames.min() < 0 or frames.max() >= self.spec.n_frames:
            raise DataError(
                f"context {i}: pc_frames must be {K} frame indices in [0, {self.spec.n_frames})"
            )
        if not np.isfinite(pos).all():
            raise DataError(f"context {i}: pc_pos holds non-finite values")
        typ = np.asarray(c.get("pc_type", np.zeros((K, P))), np.int8)
        return {"pc_pos": pos, "pc_type": typ, "pc_frames": frames}

    def _dummy_target(self) -> dict:
        # encoding reads no target; collate wants one
        n = 3
        rec = {
            "mesh_pos": np.zeros((self.spec.n_frames, n, self.spec.dim), np.float32),
            "cells": np.array([[0, 1, 2]], np.int32),
            "node_type": np.zeros(n, np.int8),
        }
        if self.spec.has_load:
            rec["node_load"] = np.zeros_like(rec["mesh_pos"])
        return target_sample(rec, self.stats, self.collider_radius)

    # ---- simulation ---------------------------------------------------------------------
    @torch.no_grad()
    def simulate(
        self,
        states: Record | Sequence[Record],
        latent: Tensor | None,
        batch_size: int = 16,
        progress: bool = False,
    ) -> np.ndarray:
        """Rollouts ``[B, T, N, D]`` (world units) of B initial states, all of the same mesh
        size; states of different sizes are simulated one batch each (call per size).

        A compiled model pads the last batch to ``batch_size`` with copies of its last
        state (dropped from the result), so that every batch has the compiled shape."""
        from tqdm import tqdm

        states = [states] if isinstance(states, dict) else list(states)
        if not states:
            raise DataError("simulate: no initial states given")
        recs = [self._check_state(s, i) for i, s in enumerate(states)]
        if self.consumes != "none" and latent is None:
            raise DataError("simulate: this model needs the latent of model.encode(...)")
        mean, scale = np.asarray(self.stats.pos_mean), float(self.stats.pos_scale)
        out = []
        for k in tqdm(range(0, len(recs), batch_size), disable=not progress, unit="batch"):
            chunk = recs[k : k + batch_size]
            pad = batch_size - len(chunk) if self.compiled else 0
            target = collate_targets(
                [
                    target_sample(r, self.stats, self.collider_radius)
                    for r in chunk + chunk[-1:] * pad
                ]
            )
            z = None if latent is None else latent.reshape(1, -1).expand(len(chunk) + pad, -1)
            pred = self._rollout(target, z).double().numpy()
            for b, r in enumerate(chunk):
                n = r["node_type"].shape[0]
                out.append((pred[b, :, :n] * scale + mean).astype(np.float32))
        return np.stack(out) if len({o.shape for o in out}) == 1 else out

    def _check_state(self, s: Record, i: int) -> Record:
        for key in ("mesh_pos", "cells", "node_type"):
            if key not in s:
                raise DataError(f"initial state {i}: missing {key!r}")
        T, D = self.spec.n_frames, self.spec.dim
        pos = np.asarray(s["mesh_pos"], np.float32)
        if pos.ndim == 2:
            pos = np.broadcast_to(pos, (T, *pos.shape)).copy()
        if pos.ndim != 3 or pos.shape[-1] != D:
            raise DataError(
                f"initial state {i}: mesh_pos must be [N, {D}] or [T, N, {D}], got {pos.shape}"
            )
        node_type = np.asarray(s["node_type"], np.int8)
        if node_type.shape != (pos.shape[1],):
            raise DataError(
                f"initial state {i}: node_type has {node_type.shape} entries for "
                f"{pos.shape[1]} nodes"
            )
        collider = node_type == 2
        if collider.any() and np.ndim(s["mesh_pos"]) == 2:
            raise DataError(
                f"initial state {i}: {int(collider.sum())} scripted collider nodes (type 2) need "
                f"their path: give mesh_pos as [T={T}, N, {D}]"
            )
        if pos.shape[0] != T:
            raise DataError(
                f"initial state {i}: {pos.shape[0]} frames; this model predicts {T} frames"
            )
        # only frame 0 and the colliders' path are inputs: nothing else can leak into the rollout
        known = np.broadcast_to(pos[:1], pos.shape).copy()
        known[:, collider] = pos[:, collider]
        cells = np.asarray(s["cells"], np.int64)
        if cells.ndim != 2 or cells.shape[1] != 3 or cells.min() < 0 or cells.max() >= pos.shape[1]:
            raise DataError(f"initial state {i}: cells must be [F, 3] node indices")
        rec = {"mesh_pos": known, "cells": cells.astype(np.int32), "node_type": node_type}
        if self.spec.has_load:
            if "node_load" not in s:
                raise DataError(
                    f"initial state {i}: this scene's model needs the known loads node_load "
                    f"[{T}, N, {D}]"
                )
            rec["node_load"] = np.asarray(s["node_load"], np.float32)
            if rec["node_load"].shape != pos.shape:
                raise DataError(f"initial state {i}: node_load must be {pos.shape}")
        return rec


def load(checkpoint: str | Path, config: str | Path | None = None, compile: bool = False) -> Model:
    """A trained model from ``checkpoint`` (verified, loaded with ``weights_only=True``).

    The scene and its collider radius come from the run's ``config.yaml`` (found beside the
    ``checkpoints/`` folder, or given as ``config``). ``compile=True`` runs rollouts through
    ``torch.compile`` (``peach.compiled``): faster per rollout once compiled, 4-45 s to
    compile each batch and mesh size."""
    from peach.training.checkpoint import load_checkpoint
    from peach.training.module import PeachModule

    path = Path(checkpoint)
    state = load_checkpoint(path, "checkpoint")
    hp = state.get("hyper_parameters")
    if not isinstance(hp, dict) or "model_cfg" not in hp:
        raise DataError(f"checkpoint={path}: not a peach training checkpoint (no hyper_parameters)")
    module = PeachModule(**hp)
    module.load_state_dict(state["state_dict"])
    module.eval()
    cfg_path = Path(config) if config else path.parent.parent / "config.yaml"
    cfg = yaml.safe_load(cfg_path.read_text()) if cfg_path.exists() else {}
    scene = (cfg.get("scene") or {}).get("name")
    radius = float((cfg.get("scene") or {}).get("collider_radius", 1.0))
    return Model(module, scene, radius, path, compiled=compile)


def contexts_from_file(path: str | Path, task: int = 0, n: int = 8) -> list[Record]:
    """The first ``n`` trajectories' observations of ``task`` in a dataset file."""
    store = TaskStore(path)
    _check_task(store, task)
    if n > store.n_traj(task):
        raise DataError(f"{path}: task {task} has {store.n_traj(task)} trajectories, asked for {n}")
    return [
        {k: store.traj(task, j)[k] for k in ("pc_pos", "pc_type", "pc_frames")} for j in range(n)
    ]


def states_from_file(path: str | Path, task: int = 0, trajs: Sequence[int] = (0,)) -> list[Record]:
    """Initial states (with their colliders' paths and loads) of trajectories of a dataset
    file, plus ``truth`` (the stored trajectory) for comparison."""
    store = TaskStore(path)
    _check_task(store, task)
    out = []
    for j in trajs:
        if not 0 <= j < store.n_traj(task):
            raise DataError(f"{path}: task {task} has no trajectory {j}")
        rec = store.traj(task, j)
        keep = ("mesh_pos", "cells", "node_type", "node_load")
        out.append({k: rec[k] for k in keep if k in rec} | {"truth": rec["mesh_pos"]})
    return out


def _check_task(store: TaskStore, task: int) -> None:
    if not 0 <= task < store.n_tasks:
        raise DataError(f"{store.path}: no task {task} (it holds {store.n_tasks})")
