"""Per-scene normalisation statistics, computed from the training split only."""

from __future__ import annotations

from dataclasses import asdict, dataclass

import numpy as np

from peach.data.format import PREDICTED_NODE_TYPES


@dataclass
class Stats:
    """Positions: x_n = (x - pos_mean) / pos_scale (one scale keeps shapes and distances
    isotropic, so point clouds, meshes and SDF values share units).  Parameters map
    [param_min, param_max] of the training split to [-1, 1], in log space for the parameters
    flagged in ``param_log`` (those a scene samples log-uniformly).  Loads: f / load_scale.
    ``disp_scale`` is the RMS displacement from the initial state of the predicted nodes (free
    and rigid; not clamped or scripted) in normalised units, the natural output scale of a
    simulator that predicts displacements.  ``point_spacing`` is the median distance from an
    observed point to its nearest neighbour in the same frame (normalised units, at the stored
    cloud size), the length scale of a point encoder's neighbourhoods."""

    pos_mean: list[float]
    pos_scale: float
    param_min: list[float]
    param_max: list[float]
    load_scale: float = 1.0
    param_log: list[bool] | None = None  # per parameter; None: all linear
    disp_scale: float = 1.0  # stats saved before it existed load as 1.0
    point_spacing: float | None = None  # None in stats saved before it existed

    def pos(self, x: np.ndarray) -> np.ndarray:
        return ((x - np.asarray(self.pos_mean)) / self.pos_scale).astype(np.float32)

    def dist(self, d: np.ndarray) -> np.ndarray:
        return (d / self.pos_scale).astype(np.float32)

    def params(self, p: np.ndarray) -> np.ndarray:
        lo, hi, p = np.asarray(self.param_min), np.asarray(self.param_max), np.asarray(p)
        if self.param_log is not None and any(self.param_log):
            log = np.asarray(self.param_log, dtype=bool)
            lo, hi, p = (np.where(log, np.log(np.where(log, a, 1.0)), a) for a in (lo, hi, p))
        return (2 * (p - lo) / np.where(hi > lo, hi - lo, 1.0) - 1).astype(np.float32)

    def load(self, f: np.ndarray) -> np.ndarray:
        return (f / self.load_scale).astype(np.float32)

    def to_dict(self) -> dict:
        return asdict(self)

    @classmethod
    def from_dict(cls, d: dict) -> Stats:
        return cls(**d)


SPACING_CLOUDS = 256  # observed frames sampled for ``point_spacing`` (one per trajectory)


def nearest_neighbour_spacing(clouds: list[np.ndarray]) -> float | None:
    """Median over points of the distance to the nearest other point of the same cloud
    (``clouds``: ``[P, D]`` arrays; repeated points, which pad a cloud with fewer hits than
    its size, count once); None when no cloud has two distinct points."""
    nn = []
    for x in clouds:
        x = np.unique(x, axis=0)
        if len(x) < 2:
            continue
        d2 = ((x[:, None, :] - x[None, :, :]) ** 2).sum(-1)
        np.fill_diagonal(d2, np.inf)
        nn.append(np.sqrt(d2.min(1)))
    return float(np.median(np.concatenate(nn))) if nn else None


def compute_stats(store, log_params: tuple[str, ...] | list[str] = ()) -> Stats:
    """Streaming statistics over every trajectory of ``store`` (a ``TaskStore``), read one
    trajectory at a time without caching (a split larger than memory streams through).

    ``log_params``: names of parameters normalised in log space (``Scene.log_params``)."""
    n, s, s2, load2, nload = 0, 0.0, 0.0, 0.0, 0
    disp2, ndisp = 0.0, 0
    params = []
    clouds = []  # raw (unnormalised) observed frames for the point spacing
    n_traj = sum(store.n_traj(i) for i in range(store.n_tasks))
    every = max(1, n_traj // SPACING_CLOUDS)
    seen = 0
    for i in range(store.n_tasks):
        params.append(store.params(i))
        for j in range(store.n_traj(i)):
            rec = store.traj(i, j, cache=False)
            x = rec["mesh_pos"].astype(np.float64).reshape(-1, rec["mesh_pos"].shape[-1])
            n += x.shape[0]
            s = s + x.sum(0)
            s2 = s2 + (x**2).sum(0)
            moving = np.isin(rec["node_type"], PREDICTED_NODE_TYPES)
            d = rec["mesh_pos"][:, moving].astype(np.float64) - rec["mesh_pos"][:1, moving]
            disp2 += float((d**2).sum())
            ndisp += d.size
            if "node_load" in rec:
                load2 += float((rec["node_load"].astype(np.float64) ** 2).sum())
                nload += rec["node_load"].size
            if seen % every == 0 and "pc_pos" in rec:
                k = rec["pc_pos"].shape[0]
                clouds.append(rec["pc_pos"][(seen // every) % k].astype(np.float64))
            seen += 1
    mean = s / n
    var = s2 / n - mean**2
    p = np.stack(params)
    names = list(store.attrs.get("param_names", []))
    unknown = sorted(set(log_params) - set(names))
    if unknown:
        raise ValueError(f"log_params {unknown} are not parameters of {store.path} ({names})")
    if (p[:, [names.index(n) for n in log_params]] <= 0).any():
        raise ValueError(f"{store.path}: log-scaled parameters {list(log_params)} must be > 0")
    load_scale = float(np.sqrt(load2 / nload)) if nload and load2 > 0 else 1.0
    pos_scale = float(np.sqrt(var.mean()))
    disp_scale = float(np.sqrt(disp2 / ndisp)) / pos_scale if ndisp and disp2 > 0 else 1.0
    spacing = nearest_neighbour_spacing(clouds)
    return Stats(
        pos_mean=mean.tolist(),
        pos_scale=pos_scale,
        param_min=p.min(0).tolist(),
        param_max=p.max(0).tolist(),
        load_scale=load_scale,
        param_log=[n in log_params for n in names] if log_params else None,
        disp_scale=disp_scale,
        point_spacing=None if spacing is None else spacing / pos_scale,
    )
