"""The report's PNG figures (matplotlib, Agg canvas; pyplot and its global state unused).

Every function draws one figure with a panel per scene, saves it and returns the colours its
artists were actually drawn in, ``{method: {"#rrggbb", ...}}``, read back from the artists, so
a test can check that a method has the same colour in every figure.
"""

from __future__ import annotations

import math
from collections import defaultdict
from pathlib import Path

import numpy as np
from matplotlib.backends.backend_agg import FigureCanvasAgg
from matplotlib.colors import to_hex
from matplotlib.figure import Figure
from matplotlib.lines import Line2D
from matplotlib.patches import Patch
from matplotlib.ticker import FuncFormatter, LogLocator, NullFormatter

from peach.report.groups import Group
from peach.report.style import (
    REFERENCE_COLOR,
    augment_label,
    method_color,
    method_label,
    scene_label,
    size_marker,
    sort_methods,
)

Colors = dict[str, set[str]]
DPI = 120


def _figure(n_panels: int, panel_w: float = 4.2, panel_h: float = 3.4, max_cols: int = 3):
    cols = max(1, min(n_panels, max_cols))
    rows = math.ceil(n_panels / cols)
    fig = Figure(figsize=(panel_w * cols, panel_h * rows + 0.9), dpi=DPI)
    FigureCanvasAgg(fig)
    axes = [fig.add_subplot(rows, cols, i + 1) for i in range(n_panels)]
    return fig, axes


def _save(fig: Figure, path: Path, handles: list) -> None:
    """Figure-level legend below the panels (as many columns as fit), then save."""
    bottom = 0.0
    if handles:
        ncol = max(1, min(len(handles), int(fig.get_figwidth() // 1.6)))
        rows = math.ceil(len(handles) / ncol)
        fig.legend(handles=handles, loc="lower center", ncol=ncol, frameon=False, fontsize=8)
        bottom = min(0.5, (0.25 * rows + 0.1) / fig.get_figheight())
    fig.tight_layout(rect=(0, bottom, 1, 1))
    fig.savefig(path, dpi=DPI)


def _log_axis(ax, values, axis: str = "y", snap: bool = False) -> None:
    """Log scale fitted to ``values``.

    ``snap`` (bars): whole-decade limits, at least one decade, so that bar lengths compare
    between panels and only powers of ten are labelled. Otherwise (points, lines) a tight
    range padded by 20 % on the log scale, so that small differences stay visible.
    """
    v = [float(x) for x in values if math.isfinite(float(x)) and float(x) > 0]
    getattr(ax, f"set_{axis}scale")("log")
    if not v:
        return
    set_lim = getattr(ax, f"set_{axis}lim")
    if snap:
        (ax.yaxis if axis == "y" else ax.xaxis).set_minor_formatter(NullFormatter())
        lo = math.floor(math.log10(min(v) / 1.05))
        hi = math.ceil(math.log10(max(v) * 1.05))
        set_lim(10.0**lo, 10.0 ** max(hi, lo + 1))
    else:
        lo, hi = math.log10(min(v)), math.log10(max(v))
        pad = max(0.2 * (hi - lo), 0.05)
        set_lim(10 ** (lo - pad), 10 ** (hi + pad))
        if hi - lo + 2 * pad > 0.5:  # labelled minor ticks would crowd each other
            (ax.yaxis if axis == "y" else ax.xaxis).set_minor_formatter(NullFormatter())


def _ms_ticks(ax) -> None:
    """Plain millisecond labels (50, 100, 200, ...) on a log x axis; denser on a narrow one."""
    lo, hi = ax.get_xlim()
    narrow = math.log10(hi / lo) < 0.6
    subs = (
        (1.0, 1.25, 1.5, 2.0, 2.5, 3.0, 4.0, 5.0, 6.0, 7.0, 8.0, 9.0) if narrow else (1.0, 2.0, 5.0)
    )
    ax.xaxis.set_major_locator(LogLocator(base=10, subs=subs))
    ax.xaxis.set_major_formatter(FuncFormatter(lambda v, _: f"{v:g}"))
    ax.xaxis.set_minor_formatter(NullFormatter())


def _low_err(mean: float, std: float) -> float:
    """Lower error-bar length on a log axis: std, clipped at a tenth of the mean."""
    if not math.isfinite(std) or not math.isfinite(mean) or mean <= 0:
        return 0.0
    return min(std, 0.9 * mean)


def _yerr(mean: float, std: float) -> list[list[float]]:
    return [[_low_err(mean, std)], [std if math.isfinite(std) else 0.0]]


def _band(mean: np.ndarray, std: np.ndarray):
    std = np.where(np.isfinite(std), std, 0.0)
    return np.maximum(mean - std, 0.1 * mean), mean + std


def _record(colors: Colors, method: str, color) -> None:
    colors[method].add(to_hex(color, keep_alpha=False))


def _method_handles(methods) -> list:
    return [Patch(color=method_color(m), label=method_label(m)) for m in sort_methods(methods)]


def _positive(x: float) -> bool:
    return math.isfinite(x) and x > 0


def main_results(path: Path, scenes: list[str], rows: dict[str, list[Group]]) -> Colors:
    """Bars of full-rollout MSE at the largest context size, per scene and method (log y)."""
    colors: Colors = defaultdict(set)
    fig, axes = _figure(len(scenes))
    methods = set()
    for ax, scene in zip(axes, scenes, strict=True):
        groups = rows[scene]
        extent = []
        for i, g in enumerate(groups):
            s = g.mse()
            methods.add(g.key.method)
            if not _positive(s.mean):
                ax.text(i, 0.5, "n/a", transform=ax.get_xaxis_transform(), ha="center")
                continue
            yerr = _yerr(s.mean, s.std)
            bars = ax.bar(
                i,
                s.mean,
                yerr=yerr,
                color=method_color(g.key.method),
                capsize=3,
                error_kw={"elinewidth": 1},
            )
            _record(colors, g.key.method, bars.patches[0].get_facecolor())
            extent += [s.mean - yerr[0][0], s.mean + yerr[1][0]]
        _log_axis(ax, extent, snap=True)
        ax.set_xticks(range(len(groups)))
        ax.set_xticklabels(
            [method_label(g.key.method) for g in groups], rotation=40, ha="right", fontsize=8
        )
        cs = sorted({g.max_context for g in groups if g.max_context is not None})
        ax.set_title(f"{scene_label(scene)} (C={'/'.join(map(str, cs))})", fontsize=10)
        ax.set_ylabel("full-rollout MSE")
        ax.grid(axis="y", which="major", alpha=0.3)
    _save(fig, path, _method_handles(methods))
    return dict(colors)


def context_size(path: Path, scenes: list[str], rows: dict[str, list[Group]]) -> Colors:
    """MSE against the number of context trajectories, one line per method (log y)."""
    colors: Colors = defaultdict(set)
    fig, axes = _figure(len(scenes))
    methods = set()
    for ax, scene in zip(axes, scenes, strict=True):
        all_c, extent = set(), []
        for g in rows[scene]:
            cs = g.contexts
            stats = [g.mse(c) for c in cs]
            mean = np.array([s.mean for s in stats])
            std = np.array([s.std for s in stats])
            keep = np.isfinite(mean) & (mean > 0)
            if not keep.any():
                continue
            x = np.array(cs)[keep]
            (line,) = ax.plot(
                x, mean[keep], marker="o", ms=4, color=method_color(g.key.method), lw=1.6
            )
            _record(colors, g.key.method, line.get_color())
            lo, hi = _band(mean[keep], std[keep])
            ax.fill_between(x, lo, hi, color=line.get_color(), alpha=0.15, lw=0)
            methods.add(g.key.method)
            all_c |= set(x.tolist())
            extent += [*lo, *hi]
        _log_axis(ax, extent)
        if all_c:
            ax.set_xticks(sorted(all_c))
        ax.set_xlabel("context size C (trajectories)")
        ax.set_ylabel("full-rollout MSE")
        ax.set_title(scene_label(scene), fontsize=10)
        ax.grid(which="major", alpha=0.3)
    _save(fig, path, _method_handles(methods))
    return dict(colors)


def ablations(path: Path, panels: list[dict]) -> Colors:
    """Bars per aux setting / augmentation on-off; reference lines for Oracle and No Context.

    ``panels``: ``{"scene", "vary" ("aux"|"augment"), "groups", "refs": [Group, ...]}``.
    """
    colors: Colors = defaultdict(set)
    fig, axes = _figure(len(panels), panel_w=3.8, max_cols=2)
    methods = set()
    ref_styles = ("--", ":", "-.")
    for ax, p in zip(axes, panels, strict=True):
        groups: list[Group] = p["groups"]
        extent = []
        for i, g in enumerate(groups):
            s = g.mse()
            methods.add(g.key.method)
            if not _positive(s.mean):
                continue
            yerr = _yerr(s.mean, s.std)
            bars = ax.bar(i, s.mean, yerr=yerr, color=method_color(g.key.method), capsize=3)
            _record(colors, g.key.method, bars.patches[0].get_facecolor())
            extent += [s.mean - yerr[0][0], s.mean + yerr[1][0]]
        for ref, ls in zip(p["refs"], ref_styles, strict=False):
            s = ref.mse()
            if _positive(s.mean):
                line = ax.axhline(s.mean, color=method_color(ref.key.method), ls=ls, lw=1.2)
                _record(colors, ref.key.method, line.get_color())
                methods.add(ref.key.method)
                extent.append(s.mean)
        k0 = groups[0].key
        if p["vary"] == "aux":
            ticks = [f"aux={g.key.aux}" for g in groups]
            what = (
                f"aux loss\n({method_label(k0.method)}, aug={augment_label(k0.augment)}, {k0.size})"
            )
        else:
            ticks = [f"aug {augment_label(g.key.augment)}" for g in groups]
            what = f"augmentation\n({method_label(k0.method)}, aux={k0.aux}, {k0.size})"
        ax.set_xticks(range(len(groups)))
        ax.set_xticklabels(ticks, fontsize=8)
        _log_axis(ax, extent, snap=True)
        ax.set_ylabel("full-rollout MSE")
        ax.set_title(f"{scene_label(p['scene'])}: {what}", fontsize=9)
        ax.grid(axis="y", alpha=0.3)
    _save(fig, path, _method_handles(methods))
    return dict(colors)


def speed_accuracy(path: Path, panels: list[dict], all_sizes: list[str]) -> Colors:
    """Inference time against MSE (log-log), Pareto front as a step line, FEM reference.

    ``panels``: ``{"scene", "points": [{"group", "x": Stat, "y": Stat}], "front": [idx],
    "fem_ms": float | None}``.
    """
    colors: Colors = defaultdict(set)
    fig, axes = _figure(len(panels), panel_w=4.6, panel_h=3.8)
    methods, sizes = set(), set()
    for ax, p in zip(axes, panels, strict=True):
        xs_all, ys_all = [], []
        n_sizes = len({pt["group"].key.size for pt in p["points"]})
        for pt in p["points"]:
            g, x, y = pt["group"], pt["x"], pt["y"]
            if not (_positive(x.mean) and _positive(y.mean)):
                continue
            c = method_color(g.key.method)
            xerr, yerr = _yerr(x.mean, x.std), _yerr(y.mean, y.std)
            ax.errorbar(
                x.mean,
                y.mean,
                xerr=xerr,
                yerr=yerr,
                fmt="none",
                ecolor=c,
                elinewidth=0.8,
                alpha=0.6,
            )
            sc = ax.scatter(
                [x.mean],
                [y.mean],
                color=c,
                marker=size_marker(g.key.size, all_sizes),
                s=46,
                edgecolors="black",
                linewidths=0.5,
                zorder=3,
            )
            _record(colors, g.key.method, sc.get_facecolor()[0])
            if n_sizes > 1:
                ax.annotate(
                    g.key.size,
                    (x.mean, y.mean),
                    textcoords="offset points",
                    xytext=(5, 4),
                    fontsize=6,
                )
            methods.add(g.key.method)
            sizes.add(g.key.size)
            xs_all += [x.mean - xerr[0][0], x.mean + xerr[1][0]]
            ys_all += [y.mean - yerr[0][0], y.mean + yerr[1][0]]
        front = [p["points"][i] for i in p["front"]]
        if front:
            fx = [pt["x"].mean for pt in front]
            fy = [pt["y"].mean for pt in front]
            ax.step(fx, fy, where="post", color=REFERENCE_COLOR, lw=1.0, alpha=0.7, zorder=2)
        fem = p.get("fem_ms")
        if fem is not None and fem > 0:
            ax.axvline(fem, color=REFERENCE_COLOR, ls="--", lw=1.2)
            ax.text(
                fem,
                0.97,
                " FEM",
                transform=ax.get_xaxis_transform(),
                va="top",
                ha="left",
                fontsize=8,
            )
            xs_all.append(fem)
        _log_axis(ax, xs_all, "x")
        _ms_ticks(ax)
        _log_axis(ax, ys_all, "y")
        ax.set_xlabel("inference time per trajectory (ms)")
        ax.set_ylabel("full-rollout MSE")
        ax.set_title(scene_label(p["scene"]), fontsize=10)
        ax.grid(which="major", alpha=0.3)
    handles = _method_handles(methods)
    handles += [
        Line2D(
            [], [], marker=size_marker(s, all_sizes), ls="", color="#bbbbbb", mec="black", label=s
        )
        for s in sorted(sizes)
    ]
    handles.append(Line2D([], [], color=REFERENCE_COLOR, lw=1.0, label="Pareto front"))
    if any(p.get("fem_ms") for p in panels):
        handles.append(Line2D([], [], color=REFERENCE_COLOR, ls="--", label="FEM"))
    _save(fig, path, handles)
    return dict(colors)


def stability(path: Path, scenes: list[str], rows: dict[str, list[Group]]) -> Colors:
    """Rollout error per time step (mean over seeds, band = std), one line per method."""
    colors: Colors = defaultdict(set)
    fig, axes = _figure(len(scenes))
    methods = set()
    for ax, scene in zip(axes, scenes, strict=True):
        extent = []
        for g in rows[scene]:
            curve = g.per_step()
            if curve is None:
                continue
            mean, std, _ = curve
            t = np.arange(1, len(mean) + 1)
            keep = np.isfinite(mean) & (mean > 0)
            if not keep.any():
                continue
            (line,) = ax.plot(t[keep], mean[keep], color=method_color(g.key.method), lw=1.5)
            _record(colors, g.key.method, line.get_color())
            lo, hi = _band(mean[keep], std[keep])
            ax.fill_between(t[keep], lo, hi, color=line.get_color(), alpha=0.12, lw=0)
            methods.add(g.key.method)
            extent += [*lo, *hi]
        _log_axis(ax, extent)
        ax.set_xlabel("time step")
        ax.set_ylabel("rollout MSE at step")
        ax.set_title(scene_label(scene), fontsize=10)
        ax.grid(which="major", alpha=0.3)
    _save(fig, path, _method_handles(methods))
    return dict(colors)
