"""Per-scene model sizing: the smallest model within a tolerance of the best MSE found.

The rule (docs/report.md, "Sizing"): a *sizing set* is the groups of one method and scene
that differ only in model size (same aux and augmentation setting and the same training
steps). In each set with two or more sizes, take the best mean full-rollout MSE at the
largest common context size; the set's choice is the size with the fewest parameters whose
mean MSE is at most ``(1 + tolerance)`` times that best. The scene's choice is that of the
set trained longest (then: with the most sizes): on a short budget every size can still sit
on the same early plateau, which would make the smallest look good enough. Shorter budgets
are reported beside it, to show how the choice moves with the budget.
"""

from __future__ import annotations

import math
from collections import defaultdict
from dataclasses import dataclass, field, replace
from pathlib import Path

from peach.report.groups import Group, Stat
from peach.report.style import fmt_ms, fmt_stat, method_color, scene_label

TOLERANCE = 0.10


@dataclass(frozen=True)
class SizingRow:
    group: Group
    n_params: int
    mse: Stat
    inference_ms: Stat
    chosen: bool


@dataclass(frozen=True)
class SizingChoice:
    scene: str
    method: str
    aux: str
    rows: list[SizingRow]  # by parameter count, smallest first
    best_mse: float
    tolerance: float
    steps: int | None = None  # training steps of the set (None: not recorded)
    # the scene's other sizing sets, longest budget first
    others: list[SizingChoice] = field(default_factory=list)

    @property
    def chosen(self) -> SizingRow:
        return next(r for r in self.rows if r.chosen)

    @property
    def steps_text(self) -> str:
        return "? steps" if self.steps is None else f"{self.steps:,} steps"


def _choice(scene: str, method: str, gs: list[Group], tolerance: float) -> SizingChoice:
    gs = sorted(gs, key=lambda g: (g.n_params(), g.key.size))
    best = min(g.mse().mean for g in gs)
    pick = next(g for g in gs if g.mse().mean <= (1 + tolerance) * best)
    rows = [SizingRow(g, int(g.n_params()), g.mse(), g.inference_ms(), g is pick) for g in gs]
    return SizingChoice(scene, method, gs[0].key.aux, rows, best, tolerance, gs[0].key.steps)


def sizing_choices(
    groups, method: str = "peach", tolerance: float = TOLERANCE
) -> dict[str, SizingChoice]:
    """One choice per scene with at least two sizes of ``method`` (see the module docstring);
    each holds the scene's other sizing sets in ``others``.

    Groups without a parameter count or a finite MSE take no part.
    """
    if not tolerance >= 0:
        raise ValueError(f"tolerance must be >= 0, got {tolerance}")
    sets: dict[tuple, list[Group]] = defaultdict(list)
    for g in groups:
        if g.key.method != method or g.n_params() is None or not math.isfinite(g.mse().mean):
            continue
        sets[(g.key.scene, g.key.aux, g.key.augment, g.key.steps)].append(g)
    by_scene: dict[str, list[SizingChoice]] = defaultdict(list)
    for (scene, *_), gs in sorted(sets.items(), key=lambda kv: tuple(map(str, kv[0]))):
        if len({g.key.size for g in gs}) >= 2:
            by_scene[scene].append(_choice(scene, method, gs, tolerance))
    out = {}
    for scene, chs in by_scene.items():
        chs.sort(key=lambda c: (-(c.steps if c.steps is not None else -1), -len(c.rows)))
        first, *rest = chs
        out[scene] = replace(first, others=rest)
    return out


def _rows_table(ch: SizingChoice) -> list[str]:
    lines = [
        "| size | parameters | MSE (mean ± std, seeds) | inference ms | chosen |",
        "|---|---|---|---|---|",
    ]
    for r in ch.rows:
        ms = fmt_ms(r.inference_ms.mean) if r.inference_ms.n else "—"
        lines.append(
            f"| {r.group.key.size} | {r.n_params:,} | "
            f"{fmt_stat(r.mse.mean, r.mse.std, r.mse.n)} | {ms} | "
            f"{'**yes**' if r.chosen else ''} |"
        )
    return lines


def table(choices: dict[str, SizingChoice]) -> str:
    lines = []
    for scene, ch in choices.items():
        lines += [
            f"### {scene_label(scene)} ({ch.method}, aux={ch.aux})",
            "",
            f"Chosen: **{ch.chosen.group.key.size}** — the smallest model within "
            f"{100 * ch.tolerance:.0f} % of the best MSE ({ch.best_mse:.3g}) after "
            f"{ch.steps_text}, the longest budget with two or more sizes.",
            "",
            *_rows_table(ch),
            "",
        ]
        for other in ch.others:
            lines += [
                f"After {other.steps_text} (aux={other.aux}) the rule would pick "
                f"**{other.chosen.group.key.size}** (best {other.best_mse:.3g}):",
                "",
                *_rows_table(other),
                "",
            ]
    return "\n".join(lines)


def _count_label(n: float, _pos: int | None = None) -> str:
    return f"{n / 1e6:.1f}M" if n >= 1e6 else f"{n / 1e3:.0f}k" if n >= 1e3 else f"{n:.0f}"


def plot(path: Path, choices: dict[str, SizingChoice]) -> None:
    """MSE against parameter count per scene: one line per training budget (the scene's
    deciding budget solid with its tolerance band, shorter ones faded), picks starred."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt
    import matplotlib.ticker

    n = len(choices)
    fig, axes = plt.subplots(1, n, figsize=(4.4 * n, 3.6), squeeze=False)
    for ax, ch in zip(axes[0], choices.values(), strict=True):
        c = method_color(ch.method)
        for k, cur in enumerate([ch, *ch.others]):
            main = k == 0
            alpha = 1.0 if main else max(0.25, 0.6 - 0.15 * (k - 1))
            x = [r.n_params for r in cur.rows]
            y = [r.mse.mean for r in cur.rows]
            err = [0.0 if math.isnan(r.mse.std) else r.mse.std for r in cur.rows]
            ax.errorbar(
                x,
                y,
                yerr=err,
                color=c,
                alpha=alpha,
                marker="o" if main else "s",
                ms=5,
                lw=1.2,
                ls="-" if main else "--",
                capsize=3,
                label=cur.steps_text,
            )
            for r in cur.rows:
                ax.annotate(
                    r.group.key.size,
                    (r.n_params, r.mse.mean),
                    textcoords="offset points",
                    xytext=(5, 5),
                    fontsize=7,
                    alpha=alpha,
                )
            pick = cur.chosen
            ax.scatter(
                [pick.n_params],
                [pick.mse.mean],
                marker="*",
                s=220 if main else 120,
                color=c,
                alpha=alpha,
                edgecolors="black",
                zorder=4,
                label=f"chosen: {pick.group.key.size}" if main else None,
            )
        ax.axhspan(ch.best_mse, (1 + ch.tolerance) * ch.best_mse, color=c, alpha=0.15, lw=0)
        ax.set_xscale("log")
        ax.set_yscale("log")
        ax.set_xlabel("parameters (encoder + simulator + aux)")
        ax.set_ylabel("full-rollout MSE")
        ax.set_title(scene_label(ch.scene), fontsize=10)
        # ticks at the sizes themselves: a few sizes rarely span a full decade
        ticks = sorted({r.n_params for cur in [ch, *ch.others] for r in cur.rows})
        ax.xaxis.set_major_locator(matplotlib.ticker.FixedLocator(ticks))
        ax.xaxis.set_major_formatter(matplotlib.ticker.FuncFormatter(_count_label))
        ax.xaxis.set_minor_locator(matplotlib.ticker.NullLocator())
        ax.grid(which="major", alpha=0.3)
        ax.legend(fontsize=7, loc="best")
    fig.tight_layout()
    fig.savefig(path, dpi=130)
    plt.close(fig)
