"""The PEACH paper's headline results, and our ratios set beside the paper's own.

The paper's main table gives the full-rollout MSE at C = 8, the mean of 4 seeds, per scene
and method. The MSE is on each dataset's normalised coordinates, so only ratios within a
scene carry over to data generated here.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

from peach.report.collect import split_scene
from peach.report.groups import Group

# The paper's main results table (Trampoline: the simulated data).
PAPER_MSE: dict[str, dict[str, float]] = {
    "deforming_block": {
        "peach": 1.47e-6,
        "pstnet": 8.73e-6,
        "gnn": 1.95e-5,
        "mango": 1.21e-6,
        "oracle": 1.30e-6,
        "oracle_mgn": 4.11e-6,
        "no_context": 5.08e-5,
        "no_context_mgn": 5.79e-5,
    },
    "sheet_deformation": {
        "peach": 1.45e-7,
        "pstnet": 2.65e-5,
        "gnn": 1.49e-6,
        "mango": 3.89e-7,
        "oracle": 4.52e-8,
        "oracle_mgn": 7.92e-7,
        "no_context": 2.66e-5,
        "no_context_mgn": 2.90e-5,
    },
    "bending_beam": {
        "peach": 2.68e-4,
        "pstnet": 1.20e-3,
        "gnn": 8.70e-4,
        "mango": 3.64e-4,
        "oracle": 2.93e-4,
        "oracle_mgn": 1.85e-3,
        "no_context": 7.89e-4,
        "no_context_mgn": 2.04e-3,
    },
    "trampoline": {
        "peach": 1.17e-5,
        "pstnet": 5.31e-5,
        "gnn": 3.13e-4,
        "mango": 2.07e-5,
        "oracle": 4.35e-6,
        "oracle_mgn": 1.43e-4,
        "no_context": 2.92e-4,
        "no_context_mgn": 8.51e-4,
    },
    # The out-of-distribution Deforming Block (Poisson's ratio from the tails)
    split_scene("deforming_block", "test_ood"): {
        "peach": 5.9e-6,
        "oracle": 4.2e-6,
        "no_context": 1.36e-4,
    },
}

# The paper's aux-loss ablation of PEACH (full-rollout MSE, C = 8).
PAPER_AUX_MSE: dict[str, dict[str, float]] = {
    "deforming_block": {"both": 1.47e-6, "param": 1.57e-6, "sdf": 1.46e-6, "none": 2.13e-6},
    "sheet_deformation": {"both": 1.45e-7, "param": 1.91e-7, "sdf": 2.29e-7, "none": 2.91e-5},
}

# (numerator, denominator): the comparisons the paper's claims rest on.
RATIOS: tuple[tuple[str, str], ...] = (
    ("peach", "no_context"),
    ("peach", "oracle"),
    ("oracle", "no_context"),
    ("pstnet", "peach"),
    ("gnn", "peach"),
    ("mango", "peach"),
    ("oracle_mgn", "oracle"),
)


@dataclass(frozen=True)
class Ratio:
    """Our MSE ratio num / den at context ``context``, beside the paper's."""

    num: str
    den: str
    context: int | None
    mean: float  # ratio of the means over seeds
    low: float  # smallest and largest per-seed ratio, over the seeds both groups have
    high: float
    n: int
    order: str  # "below", "above" (num's seed range against den's) or "overlap"
    paper: float | None

    @property
    def paper_order(self) -> str | None:
        if self.paper is None:
            return None
        return "below" if self.paper < 1 else "above"


def _values(g: Group, c: int) -> dict:
    """Seed -> MSE at context ``c``, to pair the two groups' runs seed by seed."""
    return {r.seed: r.rollout_mse[c] for r in g.runs if c in r.rollout_mse}


def ratio(scene: str, num: Group | None, den: Group | None, names: tuple[str, str]) -> Ratio:
    """Ratio of the two groups' MSE at the largest context size both were tested at; NaN
    where either group is missing or they share no context size."""
    paper = PAPER_MSE.get(scene, {})
    p = paper[names[0]] / paper[names[1]] if all(m in paper for m in names) else None
    shared = sorted(set(num.contexts) & set(den.contexts)) if num and den else []
    if not shared:
        return Ratio(*names, None, math.nan, math.nan, math.nan, 0, "overlap", p)
    c = shared[-1]
    sa, sb = num.mse(c), den.mse(c)  # every run counts, as in the other sections
    a, b = _values(num, c), _values(den, c)
    per_seed = [a[s] / b[s] for s in a if s in b and s is not None and b[s] > 0]
    if max(sa.values) < min(sb.values):
        order = "below"
    elif min(sa.values) > max(sb.values):
        order = "above"
    else:
        order = "overlap"
    lo, hi = (min(per_seed), max(per_seed)) if per_seed else (math.nan, math.nan)
    mean = sa.mean / sb.mean if sb.mean > 0 else math.nan
    return Ratio(*names, c, mean, lo, hi, len(per_seed), order, p)


def fmt_fold(x: float | None) -> str:
    """A ratio as the paper writes it: ``1/6.7`` below one, ``1.24`` or ``183`` above."""
    if x is None or not math.isfinite(x) or x <= 0:
        return "—"
    if x < 1:
        v = 1 / x
        return f"1/{v:.3g}" if v < 10 else f"1/{v:.0f}"
    return f"{x:.3g}" if x < 10 else f"{x:.0f}"


def paper_aux_relative(scene: str, settings: list[str]) -> dict[str, float]:
    """The paper's ablation MSE of each aux setting in ``settings`` divided by the best of
    them (the same normalisation as our "x best" column); empty where the paper has none."""
    paper = PAPER_AUX_MSE.get(scene, {})
    have = {a: paper[a] for a in settings if a in paper}
    if not have:
        return {}
    best = min(have.values())
    return {a: v / best for a, v in have.items()}
