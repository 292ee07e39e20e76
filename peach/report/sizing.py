"""Per-scene model sizing: the smallest model within a tolerance of the best MSE found.

The rule (docs/report.md, "Sizing"): among the groups of one method and scene that differ only
in model size (same aux and augmentation setting and training steps; the set with the most
sizes), take the best
mean full-rollout MSE at the largest common context size; the chosen size is the one with the
fewest parameters whose mean MSE is at most ``(1 + tolerance)`` times that best.
"""

from __future__ import annotations

import math
from collections import defaultdict
from dataclasses import dataclass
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

    @property
    def chosen(self) -> SizingRow:
        return next(r for r in self.rows if r.chosen)


def sizing_choices(
    groups, method: str = "peach", tolerance: float = TOLERANCE
) -> dict[str, SizingChoice]:
    """One choice per scene with at least two sizes of ``method`` (see the module docstring).

    Groups without a parameter count or a finite MSE take no part.
    """
    if not tolerance >= 0:
        raise ValueError(f"tolerance must be >= 0, got {tolerance}")
    sets: dict[tuple, list[Group]] = defaultdict(list)
    for g in groups:
        if g.key.method != method or g.n_params() is None or not math.isfinite(g.mse().mean):
            continue
        sets[(g.key.scene, g.key.aux, g.key.augment, g.key.steps)].append(g)
    by_scene: dict[str, list[Group]] = {}
    for (scene, *_), gs in sorted(sets.items(), key=lambda kv: tuple(map(str, kv[0]))):
        if len({g.key.size for g in gs}) >= 2 and len(gs) > len(by_scene.get(scene, [])):
            by_scene[scene] = gs
    out = {}
    for scene, gs in by_scene.items():
        gs = sorted(gs, key=lambda g: (g.n_params(), g.key.size))
        best = min(g.mse().mean for g in gs)
        pick = next(g for g in gs if g.mse().mean <= (1 + tolerance) * best)
        rows = [SizingRow(g, int(g.n_params()), g.mse(), g.inference_ms(), g is pick) for g in gs]
        out[scene] = SizingChoice(scene, method, gs[0].key.aux, rows, best, tolerance)
    return out


def table(choices: dict[str, SizingChoice]) -> str:
    lines = []
    for scene, ch in choices.items():
        lines += [
            f"### {scene_label(scene)} ({ch.method}, aux={ch.aux})",
            "",
            f"Chosen: **{ch.chosen.group.key.size}** — the smallest model within "
            f"{100 * ch.tolerance:.0f} % of the best MSE ({ch.best_mse:.3g}).",
            "",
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
        lines.append("")
    return "\n".join(lines)


def plot(path: Path, choices: dict[str, SizingChoice]) -> None:
    """MSE against parameter count per scene, the tolerance band and the chosen size starred."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    n = len(choices)
    fig, axes = plt.subplots(1, n, figsize=(4.4 * n, 3.6), squeeze=False)
    for ax, ch in zip(axes[0], choices.values(), strict=True):
        c = method_color(ch.method)
        x = [r.n_params for r in ch.rows]
        y = [r.mse.mean for r in ch.rows]
        err = [0.0 if math.isnan(r.mse.std) else r.mse.std for r in ch.rows]
        ax.errorbar(x, y, yerr=err, color=c, marker="o", ms=5, lw=1.2, capsize=3)
        for r in ch.rows:
            ax.annotate(
                r.group.key.size,
                (r.n_params, r.mse.mean),
                textcoords="offset points",
                xytext=(5, 5),
                fontsize=7,
            )
        ax.axhspan(ch.best_mse, (1 + ch.tolerance) * ch.best_mse, color=c, alpha=0.15, lw=0)
        pick = ch.chosen
        ax.scatter(
            [pick.n_params],
            [pick.mse.mean],
            marker="*",
            s=220,
            color=c,
            edgecolors="black",
            zorder=4,
            label=f"chosen: {pick.group.key.size}",
        )
        ax.set_xscale("log")
        ax.set_yscale("log")
        ax.set_xlabel("parameters (encoder + simulator + aux)")
        ax.set_ylabel("full-rollout MSE")
        ax.set_title(scene_label(ch.scene), fontsize=10)
        ax.grid(which="major", alpha=0.3)
        ax.legend(fontsize=7, loc="upper right")
    fig.tight_layout()
    fig.savefig(path, dpi=130)
    plt.close(fig)
