"""Tasks from a dataset file, episodes (context + target from one task), and collation."""

from __future__ import annotations

from collections.abc import Iterator, Sequence
from dataclasses import dataclass
from pathlib import Path

import h5py
import numpy as np
import torch
from torch.utils.data import Dataset, Sampler

from peach.data.batch import ContextBatch, TargetBatch, TaskBatch
from peach.data.format import check_file, task_name, traj_name
from peach.data.graph import collider_edges, median_edge_length, mesh_edges
from peach.data.normalize import Stats
from peach.errors import ConfigError, DataError


class TaskStore:
    """Read-on-demand view of one split file.

    ``cache`` keeps what was read in memory, up to ``cache_bytes`` (then the oldest entries
    are dropped), so a split larger than memory streams from disk.  The file handle is opened
    lazily per process, so a store can cross into DataLoader workers.
    """

    def __init__(
        self,
        path: str | Path,
        scene: str | None = None,
        dim: int | None = None,
        cache: bool = True,
        preset: str | None = None,
        cache_bytes: int = 4 << 30,
    ) -> None:
        self.path = Path(path)
        if not self.path.exists():
            raise DataError(f"dataset file {self.path} does not exist")
        self.attrs = check_file(self.path, scene=scene, dim=dim, preset=preset)
        self.cache, self.cache_bytes, self._cached_bytes = cache, int(cache_bytes), 0
        self._file: h5py.File | None = None
        self._traj: dict[tuple[int, int], dict[str, np.ndarray]] = {}
        f = self._h5()
        self.task_names = sorted(k for k in f if k.startswith("task_"))
        self._params = [np.asarray(f[t].attrs["params"], np.float64) for t in self.task_names]
        self._n_traj = [len([k for k in f[t] if k.startswith("traj_")]) for t in self.task_names]
        if not self.task_names:
            raise DataError(f"{self.path}: holds no task groups")

    def _h5(self) -> h5py.File:
        if self._file is None:
            self._file = h5py.File(self.path, "r")
        return self._file

    def __getstate__(self) -> dict:
        return {**self.__dict__, "_file": None}

    @property
    def n_tasks(self) -> int:
        return len(self.task_names)

    def n_traj(self, i: int) -> int:
        return self._n_traj[i]

    def params(self, i: int) -> np.ndarray:
        return self._params[i]

    def traj(self, i: int, j: int, cache: bool | None = None) -> dict[str, np.ndarray]:
        """Arrays of trajectory ``j`` of task ``i``; ``cache`` overrides the store's setting."""
        key = (i, j)
        if key in self._traj:
            return self._traj[key]
        g = self._h5()[self.task_names[i]][traj_name(j)]
        rec = {k: g[k][()] for k in g}
        if self.cache if cache is None else cache:
            self._traj[key] = rec
            self._cached_bytes += sum(a.nbytes for a in rec.values())
            while self._cached_bytes > self.cache_bytes and len(self._traj) > 1:
                old = self._traj.pop(next(iter(self._traj)))  # dicts keep insertion order
                self._cached_bytes -= sum(a.nbytes for a in old.values())
        return rec


@dataclass(frozen=True)
class Episode:
    """One sample: ``context`` trajectory indices and a ``target`` index of task ``task``;
    ``extra_targets`` are more trajectories of the same task predicted from the same context."""

    task: int
    context: tuple[int, ...]
    target: int
    extra_targets: tuple[int, ...] = ()


class EpisodeDataset(Dataset):
    """Turns an ``Episode`` into normalised tensors (see ``collate``)."""

    def __init__(
        self,
        store: TaskStore,
        stats: Stats,
        collider_radius: float = 1.0,
        with_sdf: bool = True,
        with_mesh_context: bool = False,
    ) -> None:
        self.store, self.stats = store, stats
        self.collider_radius = collider_radius  # in median mesh-edge lengths
        self.with_sdf, self.with_mesh_context = with_sdf, with_mesh_context
        self._graphs: dict[tuple[int, int], tuple[np.ndarray, np.ndarray]] = {}

    def __len__(self) -> int:
        return self.store.n_tasks

    def graph(self, i: int, j: int, rec: dict) -> tuple[np.ndarray, np.ndarray]:
        """Edges [2, E] and edge types [E] of one trajectory (cached)."""
        if (i, j) not in self._graphs:
            self._graphs[(i, j)] = build_graph(rec, self.collider_radius)
        return self._graphs[(i, j)]

    def target(self, i: int, j: int) -> dict[str, torch.Tensor]:
        rec = self.store.traj(i, j)
        return target_sample(rec, self.stats, graph=self.graph(i, j, rec))

    def context(self, i: int, idx: Sequence[int]) -> dict[str, torch.Tensor]:
        recs = [self.store.traj(i, j) for j in idx]
        return context_sample(
            recs, self.stats, recs[0]["mesh_pos"].shape[0], self.with_sdf, self.with_mesh_context
        )

    def __getitem__(self, ep: Episode) -> dict:
        return {
            "context": self.context(ep.task, ep.context),
            "target": self.target(ep.task, ep.target),
            "extra_targets": [self.target(ep.task, j) for j in ep.extra_targets],
            "params": torch.from_numpy(self.stats.params(self.store.params(ep.task))),
            "task_id": ep.task,
        }


def build_graph(rec: dict, collider_radius: float = 1.0) -> tuple[np.ndarray, np.ndarray]:
    """Edges [2, E] and edge types [E] (0 mesh, 1 collider/rigid proximity) of a trajectory
    record; ``collider_radius`` is in median mesh-edge lengths."""
    me = mesh_edges(rec["cells"])
    h = median_edge_length(rec["mesh_pos"][0], me)
    ce = collider_edges(rec["mesh_pos"], rec["node_type"], collider_radius * h)
    edges = np.concatenate([me, ce], axis=1)
    etype = np.concatenate([np.zeros(me.shape[1]), np.ones(ce.shape[1])]).astype(np.int64)
    return edges, etype


def target_sample(
    rec: dict,
    stats: Stats,
    collider_radius: float = 1.0,
    graph: tuple[np.ndarray, np.ndarray] | None = None,
) -> dict[str, torch.Tensor]:
    """One target's normalised tensors (see ``collate``) from a trajectory record."""
    edges, etype = graph if graph is not None else build_graph(rec, collider_radius)
    out = {
        "mesh_pos": torch.from_numpy(stats.pos(rec["mesh_pos"])),
        "node_type": torch.from_numpy(rec["node_type"].astype(np.int64)),
        "edges": torch.from_numpy(edges),
        "edge_type": torch.from_numpy(etype),
    }
    if "node_load" in rec:
        out["node_load"] = torch.from_numpy(stats.load(rec["node_load"]))
    return out


def context_sample(
    recs: Sequence[dict],
    stats: Stats,
    n_frames: int,
    with_sdf: bool = False,
    with_mesh_context: bool = False,
) -> dict[str, torch.Tensor]:
    """One task's normalised context tensors from C trajectory records of ``n_frames``."""
    out = {
        "pc_pos": torch.from_numpy(np.stack([stats.pos(r["pc_pos"]) for r in recs])),
        "pc_type": torch.from_numpy(np.stack([r["pc_type"].astype(np.int64) for r in recs])),
        "pc_time": torch.from_numpy(
            np.stack([r["pc_frames"] / max(n_frames - 1, 1) for r in recs]).astype(np.float32)
        ),
    }
    if with_sdf:
        out["sdf_query"] = torch.from_numpy(np.stack([stats.pos(r["sdf_query"]) for r in recs]))
        out["sdf_value"] = torch.from_numpy(np.stack([stats.dist(r["sdf_value"]) for r in recs]))
    if with_mesh_context:
        out["mesh_ctx"] = [torch.from_numpy(stats.pos(r["mesh_pos"])) for r in recs]
    return out


class EpisodeSampler(Sampler[list[Episode]]):
    """Training batches: tasks shuffled per epoch, one context size C ~ U{c_min..c_max} per
    batch, ``targets_per_task`` targets and C context trajectories drawn from the same task,
    all distinct (several targets share one encoding of the context, as in MaNGO).

    ``batch_size`` is the global batch. Under data parallelism every process draws the same
    global batches and keeps its ``rank``-th share of ``world_size``, so the processes
    together train on what one process would have; a batch with fewer episodes than
    processes (an epoch's short last batch) is repeated cyclically to fill every share.
    """

    def __init__(
        self,
        store: TaskStore,
        batch_size: int,
        c_min: int,
        c_max: int,
        seed: int,
        targets_per_task: int = 1,
        rank: int = 0,
        world_size: int = 1,
    ) -> None:
        if not 0 <= rank < world_size:
            raise ValueError(f"rank {rank} of world size {world_size}")
        self.rank, self.world_size = rank, world_size
        self.store, self.batch_size, self.c_min, self.c_max, self.seed = (
            store,
            batch_size,
            c_min,
            c_max,
            seed,
        )
        if targets_per_task < 1:
            raise ConfigError(f"trainer.targets_per_task must be >= 1, got {targets_per_task}")
        self.targets_per_task = targets_per_task
        self.epoch = 0
        self.skip = 0  # batches of the next epoch already trained (a run resumed mid-epoch)
        fewest = min(store.n_traj(i) for i in range(store.n_tasks))
        need = c_max + targets_per_task
        if need > fewest:
            raise DataError(
                f"context size up to {c_max} with {targets_per_task} target(s) per task needs "
                f"{need} trajectories per task, but a task of {store.path} has only {fewest}; "
                "lower trainer.context_max or trainer.targets_per_task"
            )

    def __len__(self) -> int:
        return -(-self.store.n_tasks // self.batch_size)

    def start_at(self, step: int) -> None:
        """Continue a run from optimiser step ``step``: the next iteration yields the batches
        an uninterrupted run would have trained on from there (one batch per step)."""
        self.epoch, self.skip = divmod(int(step), len(self))

    def __iter__(self) -> Iterator[list[Episode]]:
        rng = np.random.default_rng([self.seed, self.epoch])
        self.epoch += 1
        skip, self.skip = self.skip, 0
        order = rng.permutation(self.store.n_tasks)
        for b in range(len(self)):
            C = int(rng.integers(self.c_min, self.c_max + 1))
            batch = []
            for i in order[b * self.batch_size : (b + 1) * self.batch_size]:
                perm = rng.permutation(self.store.n_traj(int(i)))
                k = self.targets_per_task
                ctx = tuple(int(x) for x in perm[1 : C + 1])
                extra = tuple(int(x) for x in perm[C + 1 : C + k])
                batch.append(Episode(int(i), ctx, int(perm[0]), extra))
            if b >= skip:  # skipped batches still draw, so the rest of the epoch is unchanged
                yield self._share(batch)

    def _share(self, batch: list[Episode]) -> list[Episode]:
        w = self.world_size
        if w == 1:
            return batch
        if len(batch) < w:
            batch = [batch[k % len(batch)] for k in range(w)]
        n = len(batch)
        return batch[self.rank * n // w : (self.rank + 1) * n // w]


def eval_episodes(
    store: TaskStore, C: int, n_context_max: int = 8, max_targets: int | None = None
) -> list[Episode]:
    """Context = the task's first C trajectories; targets = those from index n_context_max on,
    the same for every C so that errors at different C compare the same rollouts."""
    eps = []
    for i in range(store.n_tasks):
        targets = list(range(n_context_max, store.n_traj(i)))[:max_targets]
        if C > n_context_max or not targets:
            raise DataError(
                f"{store.path}: task {task_name(i)} has {store.n_traj(i)} trajectories; evaluation "
                f"at context size {C} needs more than {n_context_max}"
            )
        eps += [Episode(i, tuple(range(C)), j) for j in targets]
    return eps


def _pad(xs: Sequence[torch.Tensor], dim: int, value=0) -> torch.Tensor:
    """Stack tensors after padding axis ``dim`` (of each) to the longest."""
    n = max(x.shape[dim] for x in xs)
    out = []
    for x in xs:
        pad_shape = list(x.shape)
        pad_shape[dim] = n - x.shape[dim]
        out.append(torch.cat([x, x.new_full(pad_shape, value)], dim=dim))
    return torch.stack(out)


def collate_targets(tg: list[dict]) -> TargetBatch:
    """Pad the nodes and edges of ``target_sample`` dicts to the largest graph."""
    n_nodes = [t["node_type"].shape[0] for t in tg]
    node_mask = _pad([torch.ones(n, dtype=torch.bool) for n in n_nodes], 0, False)
    # padded edges point at node 0 and are masked out
    edges = _pad([t["edges"] for t in tg], 1, 0)
    edge_mask = _pad([torch.ones(t["edges"].shape[1], dtype=torch.bool) for t in tg], 0, False)
    T = tg[0]["mesh_pos"].shape[0]
    return TargetBatch(
        mesh_pos=_pad([t["mesh_pos"] for t in tg], 1),
        node_type=_pad([t["node_type"] for t in tg], 0, 1),  # padding counts as clamped
        node_mask=node_mask,
        edges=edges,
        edge_mask=edge_mask,
        edge_type=_pad([t["edge_type"] for t in tg], 0),
        time=torch.linspace(0, 1, T),
        node_load=_pad([t["node_load"] for t in tg], 1) if "node_load" in tg[0] else None,
    )


def collate(samples: list[dict]) -> TaskBatch:
    """Pad nodes and edges to the largest graph of the batch and build a ``TaskBatch``.

    Each sample's target comes first, then its ``extra_targets``; ``TaskBatch.target_task``
    says which sample every target row belongs to (None when each has exactly one).
    """
    tg, owner = [], []
    for b, s in enumerate(samples):
        for t in [s["target"], *s.get("extra_targets", [])]:
            tg.append(t)
            owner.append(b)
    target = collate_targets(tg)
    cx = [s["context"] for s in samples]
    C = cx[0]["pc_pos"].shape[0]
    mesh_pos = mesh_node_mask = None
    if "mesh_ctx" in cx[0]:
        flat = [m for c in cx for m in c["mesh_ctx"]]
        mesh_pos = _pad(flat, 1).unflatten(0, (len(cx), C))
        mesh_node_mask = _pad(
            [torch.ones(m.shape[1], dtype=torch.bool) for m in flat], 0, False
        ).unflatten(0, (len(cx), C))
    context = ContextBatch(
        pc_pos=torch.stack([c["pc_pos"] for c in cx]),
        pc_type=torch.stack([c["pc_type"] for c in cx]),
        pc_time=torch.stack([c["pc_time"] for c in cx]),
        mask=torch.ones(len(cx), C, dtype=torch.bool),
        sdf_query=torch.stack([c["sdf_query"] for c in cx]) if "sdf_query" in cx[0] else None,
        sdf_value=torch.stack([c["sdf_value"] for c in cx]) if "sdf_value" in cx[0] else None,
        mesh_pos=mesh_pos,
        mesh_node_mask=mesh_node_mask,
    )
    return TaskBatch(
        context=context,
        target=target,
        params=torch.stack([s["params"] for s in samples]),
        task_id=torch.tensor([s["task_id"] for s in samples]),
        target_task=torch.tensor(owner) if len(owner) > len(samples) else None,
    )
