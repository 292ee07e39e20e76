"""Read a run's ``latents.npz`` and project the task latents onto their principal components.

``latents.npz`` (written by ``peach.training.run`` for methods with a latent) holds
``latents [tasks, d]`` (each test task's aggregated latent), ``params [tasks, A]`` (the task's
raw physical parameters) and ``param_names [A]``. PCA here is plain numpy: the latents are
centred and the SVD gives the components, so the report needs no scikit-learn.
"""

from __future__ import annotations

import math
import zipfile
from dataclasses import dataclass
from pathlib import Path

import numpy as np


@dataclass(frozen=True)
class Latents:
    latents: np.ndarray  # [tasks, d]
    params: np.ndarray  # [tasks, A]
    param_names: tuple[str, ...]

    @property
    def n_tasks(self) -> int:
        return int(self.latents.shape[0])

    @property
    def dim(self) -> int:
        return int(self.latents.shape[1])


@dataclass(frozen=True)
class Projection:
    """The latents on their first two principal components."""

    scores: np.ndarray  # [tasks, 2]; PC2 is 0 where the latents span a single direction
    explained: tuple[float, float]  # fraction of the latents' variance per component
    pc1_corr: tuple[float, ...]  # |Pearson r| of PC1 with each parameter (NaN: undefined)


def load_latents(path: Path) -> Latents | str:
    """The arrays of ``path``, or why they cannot be used (a sentence)."""
    try:
        if not zipfile.is_zipfile(path):
            return "not an .npz archive"
        with np.load(path, allow_pickle=False) as z:
            missing = [k for k in ("latents", "params", "param_names") if k not in z.files]
            if missing:
                return "missing arrays: " + ", ".join(missing)
            arrays = {}
            for k in ("latents", "params", "param_names"):
                try:
                    arrays[k] = np.asarray(z[k])
                except ValueError as exc:
                    if "pickle" in str(exc):  # object arrays are not read (no unpickling)
                        return f"{k} is stored as Python objects, not as a plain array"
                    raise
    except (OSError, ValueError, EOFError, zipfile.BadZipFile) as exc:
        return f"unreadable ({type(exc).__name__}: {exc})"
    lat, par, names = arrays["latents"], arrays["params"], arrays["param_names"]
    if lat.ndim == 1:
        lat = lat[:, None]
    names = names.reshape(-1)
    if par.ndim == 1:
        par = par[:, None] if names.size == 1 else par[None, :]
    if lat.ndim != 2 or lat.shape[1] == 0:
        return f"latents has shape {lat.shape}, not [tasks, d]"
    if par.ndim != 2 or par.shape[0] != lat.shape[0] or par.shape[1] != names.size:
        return (
            f"params has shape {par.shape}, not [tasks, A] = [{lat.shape[0]}, {names.size}] "
            "(tasks of latents, length of param_names)"
        )
    if lat.shape[0] < 3:
        return f"only {lat.shape[0]} tasks (PCA needs at least 3)"
    try:
        lat = lat.astype(float)
        par = par.astype(float)
    except (TypeError, ValueError):
        return "latents and params must be numeric"
    if not np.isfinite(lat).all():
        return "latents hold non-finite values"
    return Latents(lat, par, tuple(str(n) for n in names))


def pca2(x: np.ndarray) -> tuple[np.ndarray, tuple[float, float]]:
    """Scores on the first two principal components of ``x [n, d]`` and their explained
    variance ratios. Each component's sign makes its largest loading positive, so the plot
    does not flip between runs of the same data."""
    xc = x - x.mean(axis=0, keepdims=True)
    u, s, vt = np.linalg.svd(xc, full_matrices=False)
    k = min(2, s.size)
    scores = np.zeros((x.shape[0], 2))
    scores[:, :k] = u[:, :k] * s[:k]
    for j in range(k):
        if vt[j, np.argmax(np.abs(vt[j]))] < 0:
            scores[:, j] *= -1
    total = float(np.sum(s**2))
    ratio = [float(s[j] ** 2 / total) if total > 0 and j < k else 0.0 for j in range(2)]
    if total <= 0:
        ratio = [math.nan, math.nan]
    return scores, (ratio[0], ratio[1])


def abs_pearson(a: np.ndarray, b: np.ndarray) -> float:
    """|Pearson correlation| over the entries where both are finite; NaN when undefined
    (fewer than 3 such entries, or one of them constant)."""
    a, b = np.asarray(a, dtype=float), np.asarray(b, dtype=float)
    ok = np.isfinite(a) & np.isfinite(b)
    if ok.sum() < 3:
        return math.nan
    a, b = a[ok] - a[ok].mean(), b[ok] - b[ok].mean()
    den = math.sqrt(float(np.sum(a**2)) * float(np.sum(b**2)))
    if not den > 0:
        return math.nan
    return min(1.0, abs(float(np.sum(a * b)) / den))


def project(lat: Latents) -> Projection:
    scores, explained = pca2(lat.latents)
    corr = tuple(abs_pearson(scores[:, 0], lat.params[:, j]) for j in range(lat.params.shape[1]))
    return Projection(scores, explained, corr)
