"""Group runs into replicates (seeds) and pick the groups each report section shows."""

from __future__ import annotations

import math
from collections import defaultdict
from dataclasses import dataclass, field

import numpy as np

from peach.methods import methods
from peach.report.collect import GroupKey, Run

# Each method's aux setting in conf/method/*.yaml: the variant a main-results bar shows.
DEFAULT_AUX: dict[str, str] = {
    m.name: m.components["aux"] for m in methods().values() if "aux" in m.components
}


@dataclass(frozen=True)
class Stat:
    """Mean and sample standard deviation (ddof=1; NaN for one value) over seeds."""

    mean: float
    std: float
    n: int
    values: tuple[float, ...] = ()


def mean_std(values) -> Stat:
    v = np.asarray([float(x) for x in values], dtype=float)
    if v.size == 0:
        return Stat(math.nan, math.nan, 0, ())
    std = float(np.std(v, ddof=1)) if v.size > 1 else math.nan
    return Stat(float(np.mean(v)), std, int(v.size), tuple(v.tolist()))


@dataclass
class Group:
    key: GroupKey
    runs: list[Run] = field(default_factory=list)
    # set by group_runs: another group of the same scene, method, aux, augmentation and size
    # was trained for another number of steps, so labels name the steps
    show_steps: bool = False

    @property
    def n(self) -> int:
        return len(self.runs)

    @property
    def variant_default(self) -> bool | None:
        """Whether the group's variant settings are the configs' defaults: True for a group
        without a variant, None when unknown (see ``peach.report.defaults``)."""
        if not self.key.variant:
            return True
        return self.runs[0].variant_default if self.runs else None

    @property
    def seeds(self) -> list:
        return sorted((r.seed for r in self.runs), key=lambda s: (s is None, s))

    @property
    def contexts(self) -> list[int]:
        """Context sizes every run of the group was tested at."""
        common = set.intersection(*(set(r.rollout_mse) for r in self.runs))
        return sorted(common)

    @property
    def max_context(self) -> int | None:
        cs = self.contexts
        return cs[-1] if cs else None

    def mse(self, context: int | None = None) -> Stat:
        """Full-rollout MSE at ``context`` (default: the largest common context size)."""
        c = self.max_context if context is None else context
        if c is None:
            return mean_std([])
        return mean_std(r.rollout_mse[c] for r in self.runs if c in r.rollout_mse)

    def point_to_mesh(self) -> Stat:
        """Point-to-mesh distance at the largest context (runs that measured it)."""
        return mean_std(r.point_to_mesh for r in self.runs if r.point_to_mesh is not None)

    def inference_ms(self) -> Stat:
        return mean_std(r.inference_ms for r in self.runs if r.inference_ms is not None)

    def n_params(self) -> int | None:
        ps = [r.n_params for r in self.runs if r.n_params is not None]
        return int(round(float(np.mean(ps)))) if ps else None

    def devices(self) -> list[str]:
        return sorted({r.device for r in self.runs if r.device})

    def per_step_runs(self) -> list[Run]:
        return [r for r in self.runs if r.per_step]

    def per_step(self) -> tuple[np.ndarray, np.ndarray, int] | None:
        """Mean and std curve over seeds (truncated to the shortest run), and n."""
        rs = self.per_step_runs()
        if not rs:
            return None
        t = min(len(r.per_step) for r in rs)
        a = np.asarray([r.per_step[:t] for r in rs], dtype=float)
        std = a.std(axis=0, ddof=1) if len(rs) > 1 else np.full(t, np.nan)
        return a.mean(axis=0), std, len(rs)

    def growth(self) -> Stat:
        """Final-step / first-step rollout error per seed."""
        ratios = []
        for r in self.per_step_runs():
            first, last = r.per_step[0], r.per_step[-1]
            ratios.append(last / first if first > 0 else math.nan)
        return mean_std(ratios)

    def stability_runs(self) -> list[Run]:
        return [r for r in self.runs if r.stability is not None]

    def diverged(self) -> Stat:
        """Fraction of test rollouts that diverged (``stability.diverged_fraction``)."""
        return mean_std(
            r.stability.diverged_fraction
            for r in self.stability_runs()
            if r.stability.diverged_fraction is not None
        )

    def robustness(self, kind: str) -> tuple[list[float], list[Stat]] | None:
        """MSE against the ``kind`` ("noise" or "dropout") level, mean ± std over seeds.

        Only levels every run with that curve was tested at; NaN values (no finite rollout)
        are left out of a level's statistics. None when no run has the curve (or the runs share
        no level).
        """
        curves = [getattr(r.stability, kind) for r in self.stability_runs()]
        curves = [c for c in curves if c]
        if not curves:
            return None
        levels = sorted(set.intersection(*(set(c) for c in curves)))
        if not levels:
            return None
        stats = [mean_std(c[x] for c in curves if math.isfinite(c[x])) for x in levels]
        return levels, stats

    def _first_run_with(self, attr: str) -> Run | None:
        rs = [r for r in self.runs if getattr(r, attr) is not None]
        rs.sort(key=lambda r: (r.seed is None, r.seed or 0, str(r.metrics_path)))
        return rs[0] if rs else None

    def latents_run(self) -> Run | None:
        """The first seed's run (lowest seed, unknown seeds last) that has a latents file."""
        return self._first_run_with("latents_path")

    def qualitative_run(self) -> Run | None:
        """The first seed's run (lowest seed, unknown seeds last) with a qualitative.npz."""
        return self._first_run_with("qualitative_path")

    @property
    def size_text(self) -> str:
        """The model size label, plus the training steps where they tell groups apart and any
        other differing settings (``enc64-sim48x8, 4000 steps, trainer.lr=0.003``)."""
        text = self.key.size
        if self.show_steps:
            steps = "?" if self.key.steps is None else str(self.key.steps)
            text = f"{text}, {steps} steps"
        return f"{text}, {self.key.variant}" if self.key.variant else text

    def label(self) -> str:
        from peach.report.style import augment_label

        return f"aux={self.key.aux}, aug={augment_label(self.key.augment)}, {self.size_text}"


def group_runs(runs) -> list[Group]:
    """Runs grouped by :class:`GroupKey` (sorted); groups that differ from another only in
    the training steps get ``show_steps``."""
    by: dict[GroupKey, Group] = {}
    for r in runs:
        by.setdefault(r.key, Group(r.key)).runs.append(r)
    steps: dict[tuple, set] = defaultdict(set)
    for k in by:
        steps[_but_steps(k)].add(k.steps)
    for k, g in by.items():
        g.show_steps = len(steps[_but_steps(k)]) > 1
    return sorted(by.values(), key=lambda g: g.key.sort_key())


def _but_steps(k: GroupKey) -> tuple:
    return (k.scene, k.method, k.aux, k.augment, k.size, k.variant)


def preference(g: Group, size_votes: dict | None = None, steps_votes: dict | None = None) -> tuple:
    """Sort key of a method's groups, best first: the method's default aux setting,
    augmentation on, the model size most other methods of the scene share (so bars compare
    models of one size), then the training steps most methods share, the variant of the
    current config defaults (``Run.variant_default``), most seeds, the longer training, then
    by name."""
    default = DEFAULT_AUX.get(g.key.method)
    votes = (size_votes or {}).get((g.key.scene, g.key.size), 0)
    s_votes = (steps_votes or {}).get((g.key.scene, g.key.steps), 0)
    return (
        default is not None and g.key.aux != default,
        {True: 0, None: 1, False: 2}[g.key.augment],
        -votes,
        -s_votes,
        {True: 0, None: 1, False: 2}[g.variant_default],
        -g.n,
        -(g.key.steps or 0),
        g.key.size,
        g.key.aux,
    )


def primary_groups(groups) -> dict[tuple[str, str], Group]:
    """The group shown for each (scene, method): see :func:`preference`."""
    groups = list(groups)
    methods_by_size: dict[tuple[str, str], set[str]] = defaultdict(set)
    methods_by_steps: dict[tuple[str, int | None], set[str]] = defaultdict(set)
    for g in groups:
        methods_by_size[(g.key.scene, g.key.size)].add(g.key.method)
        methods_by_steps[(g.key.scene, g.key.steps)].add(g.key.method)
    votes = {k: len(v) for k, v in methods_by_size.items()}
    s_votes = {k: len(v) for k, v in methods_by_steps.items()}
    best: dict[tuple[str, str], Group] = {}
    for g in groups:
        k = (g.key.scene, g.key.method)
        if k not in best or preference(g, votes, s_votes) < preference(best[k], votes, s_votes):
            best[k] = g
    return best


def speed_groups(groups, timed=None) -> dict[tuple[str, str, str], Group]:
    """One group per (scene, method, model size) with timing data, chosen as the primary.

    ``timed(group)`` says whether a group has a timing (default: its runs measured one)."""
    timed = timed or (lambda g: g.inference_ms().n > 0)
    best: dict[tuple[str, str, str], Group] = {}
    for g in groups:
        if not timed(g) or g.max_context is None:
            continue
        k = (g.key.scene, g.key.method, g.key.size)
        if k not in best or preference(g) < preference(best[k]):
            best[k] = g
    return best


def ablation_set(groups, primary: Group | None, vary: str) -> list[Group]:
    """Groups of one scene and method that differ only in ``vary`` ("aux" or "augment");
    model size and training steps are held fixed.

    Of the candidate sets (one per value of the other fields) the one with the most variants
    wins, ties going to the set that holds ``primary``. Fewer than two variants: ``[]``.
    """
    fixed = ("augment", "size", "steps") if vary == "aux" else ("aux", "size", "steps")
    sets: dict[tuple, list[Group]] = defaultdict(list)
    for g in groups:
        if vary == "augment" and g.key.augment is None:
            continue
        sets[tuple(getattr(g.key, f) for f in fixed)].append(g)
    if not sets:
        return []
    home = tuple(getattr(primary.key, f) for f in fixed) if primary is not None else None
    best = max(sets, key=lambda k: (len(sets[k]), k == home, tuple(map(str, k))))
    chosen = sets[best]
    return chosen if len(chosen) >= 2 else []


def pareto_front(points) -> list[int]:
    """Indices of the non-dominated points of ``[(x, y), ...]`` (both minimised), by x.

    A point is dominated when another is no worse in both coordinates and better in one.
    Points with a NaN coordinate are never on the front.
    """
    pts = [(float(x), float(y)) for x, y in points]
    front = []
    for i, (x, y) in enumerate(pts):
        if math.isnan(x) or math.isnan(y):
            continue
        dominated = any(
            (qx <= x and qy <= y) and (qx < x or qy < y)
            for j, (qx, qy) in enumerate(pts)
            if j != i and not (math.isnan(qx) or math.isnan(qy))
        )
        if not dominated:
            front.append(i)
    return sorted(front, key=lambda i: (pts[i][0], pts[i][1]))
