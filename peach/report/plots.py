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
    BODY_COLOR,
    OBJECT_POINT_COLOR,
    PARAM_CMAP,
    REFERENCE_COLOR,
    TRUTH_COLOR,
    TRUTH_UNDERLAY_COLOR,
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
    """Plain millisecond labels (50, 100, 200, ...) on a log x axis; denser on a narrow one,
    decades only on a wide one."""
    lo, hi = ax.get_xlim()
    decades = math.log10(hi / lo)
    if decades < 0.6:
        subs = (1.0, 1.25, 1.5, 2.0, 2.5, 3.0, 4.0, 5.0, 6.0, 7.0, 8.0, 9.0)
    elif decades <= 3:
        subs = (1.0, 2.0, 5.0)
    else:  # e.g. test-time optimisation beside encoders: only whole decades fit
        subs = (1.0,)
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
            what = f"aux loss\n({method_label(k0.method)}, aug={augment_label(k0.augment)}, {groups[0].size_text})"
        else:
            ticks = [f"aug {augment_label(g.key.augment)}" for g in groups]
            what = f"augmentation\n({method_label(k0.method)}, aux={k0.aux}, {groups[0].size_text})"
        ax.set_xticks(range(len(groups)))
        ax.set_xticklabels(ticks, fontsize=8)
        _log_axis(ax, extent, snap=True)
        ax.set_ylabel("full-rollout MSE")
        ax.set_title(f"{scene_label(p['scene'])}: {what}", fontsize=9)
        ax.grid(axis="y", alpha=0.3)
    _save(fig, path, _method_handles(methods))
    return dict(colors)


def paper_comparison(path: Path, panels: list[dict]) -> Colors:
    """Per scene, each ratio of ``paper.RATIOS``: ours (filled, in the numerator method's
    colour, bar from the smallest to the largest single-seed ratio) beside the paper's
    (hollow), log y, with the line of equal MSE.

    ``panels``: ``{"scene", "ratios": [paper.Ratio, ...]}``.
    """
    colors: Colors = defaultdict(set)
    fig, axes = _figure(len(panels), panel_w=4.6)
    methods = set()
    for ax, p in zip(axes, panels, strict=True):
        extent = []
        for i, r in enumerate(p["ratios"]):
            if _positive(r.mean):
                lo = r.mean - r.low if _positive(r.low) else 0.0
                hi = r.high - r.mean if _positive(r.high) else 0.0
                line = ax.errorbar(
                    i - 0.12,
                    r.mean,
                    yerr=[[max(lo, 0.0)], [max(hi, 0.0)]],
                    fmt="o",
                    color=method_color(r.num),
                    capsize=3,
                )
                _record(colors, r.num, line.lines[0].get_color())
                methods.add(r.num)
                extent += [r.mean, r.low, r.high]
            if r.paper is not None:
                ax.plot(i + 0.12, r.paper, "o", mfc="none", color=REFERENCE_COLOR)
                extent.append(r.paper)
        ax.axhline(1.0, color=REFERENCE_COLOR, lw=0.8, ls=":")
        _log_axis(ax, [x for x in extent + [1.0] if _positive(x)])
        ax.set_xticks(range(len(p["ratios"])))
        ax.set_xticklabels(
            [f"{method_label(r.num)} /\n{method_label(r.den)}" for r in p["ratios"]],
            rotation=40,
            ha="right",
            fontsize=7,
        )
        ax.set_ylabel("MSE ratio")
        ax.set_title(scene_label(p["scene"]), fontsize=10)
        ax.grid(axis="y", which="major", alpha=0.3)
    handles = _method_handles(methods) + [
        Line2D([], [], marker="o", ls="", mfc="none", color=REFERENCE_COLOR, label="paper")
    ]
    _save(fig, path, handles)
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
        n_sizes = len({pt["group"].size_text for pt in p["points"]})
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
                    g.size_text,
                    (x.mean, y.mean),
                    textcoords="offset points",
                    xytext=(5, 4),
                    fontsize=6,
                )
            methods.add(g.key.method)
            sizes.add(g.key.size)
            xs_all += [x.mean - xerr[0][0], x.mean + xerr[1][0]]
            ys_all += [y.mean - yerr[0][0], y.mean + yerr[1][0]]
        for t in p.get("tto", ()):
            if not (_positive(t.inference_ms) and _positive(t.mse)):
                continue
            ax.scatter(
                [t.inference_ms],
                [t.mse],
                color=method_color(t.method),
                marker="*",
                s=120,
                edgecolors="black",
                linewidths=0.6,
                zorder=4,
            )
            ax.annotate(
                t.label, (t.inference_ms, t.mse), textcoords="offset points", xytext=(6, -8),
                fontsize=6,
            )  # fmt: skip
            xs_all.append(t.inference_ms)
            ys_all.append(t.mse)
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


ROBUSTNESS_PANELS: dict[str, tuple[str, str]] = {
    "noise": ("MSE vs test-time noise", "test-time point-cloud noise std (normalised)"),
    "dropout": ("MSE vs dropout fraction", "fraction of context points dropped"),
}


def stability_panels(groups: list[Group]) -> list[str]:
    """The stability panels a scene's groups fill: "per_step", "noise", "dropout"."""
    kinds = ["per_step"] if any(g.per_step() is not None for g in groups) else []
    return kinds + [k for k in ROBUSTNESS_PANELS if any(g.robustness(k) for g in groups)]


def _per_step_panel(ax, groups: list[Group], colors: Colors, methods: set) -> None:
    extent = []
    for g in groups:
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
    ax.grid(which="major", alpha=0.3)


def _robustness_panel(
    ax, kind: str, groups: list[Group], colors: Colors, methods: set
) -> list[int]:
    """MSE against the perturbation level (mean over seeds, band = std, log y); returns the
    context sizes the curves were measured at."""
    extent, contexts = [], set()
    for g in groups:
        curve = g.robustness(kind)
        if curve is None:
            continue
        levels, stats = curve
        x = np.array(levels, dtype=float)
        mean = np.array([s.mean for s in stats])
        std = np.array([s.std for s in stats])
        keep = np.isfinite(mean) & (mean > 0)
        if not keep.any():
            continue
        (line,) = ax.plot(
            x[keep], mean[keep], marker="o", ms=4, color=method_color(g.key.method), lw=1.5
        )
        _record(colors, g.key.method, line.get_color())
        lo, hi = _band(mean[keep], std[keep])
        ax.fill_between(x[keep], lo, hi, color=line.get_color(), alpha=0.12, lw=0)
        methods.add(g.key.method)
        extent += [*lo, *hi]
        contexts |= {
            r.stability.context_size for r in g.stability_runs() if r.stability.context_size
        }
    _log_axis(ax, extent)
    ax.set_xlabel(ROBUSTNESS_PANELS[kind][1])
    ax.set_ylabel("full-rollout MSE")
    ax.grid(which="major", alpha=0.3)
    return sorted(contexts)


def stability(path: Path, scenes: list[str], rows: dict[str, list[Group]]) -> Colors:
    """Rollout error per time step (mean over seeds, band = std), one line per method.

    Where runs have a ``stability`` block, each scene is a row of panels: per-step error,
    MSE against test-time noise and MSE against point dropout (a panel no run of any scene
    has is left out; a cell only its scene lacks stays empty).
    """
    colors: Colors = defaultdict(set)
    methods: set = set()
    kinds_of = {s: stability_panels(rows[s]) for s in scenes}
    columns = [
        k for k in ("per_step", *ROBUSTNESS_PANELS) if any(k in v for v in kinds_of.values())
    ]
    if columns in ([], ["per_step"]):  # runs without a stability block: one panel per scene
        fig, axes = _figure(len(scenes))
        for ax, scene in zip(axes, scenes, strict=True):
            _per_step_panel(ax, rows[scene], colors, methods)
            ax.set_title(scene_label(scene), fontsize=10)
        _save(fig, path, _method_handles(methods))
        return dict(colors)

    n_cols = len(columns)
    fig = Figure(figsize=(4.2 * n_cols, 3.4 * len(scenes) + 0.9), dpi=DPI)
    FigureCanvasAgg(fig)
    for i, scene in enumerate(scenes):
        for j, kind in enumerate(columns):
            if kind not in kinds_of[scene]:
                continue
            ax = fig.add_subplot(len(scenes), n_cols, i * n_cols + j + 1)
            if kind == "per_step":
                _per_step_panel(ax, rows[scene], colors, methods)
                title = "error per time step"
            else:
                cs = _robustness_panel(ax, kind, rows[scene], colors, methods)
                title = ROBUSTNESS_PANELS[kind][0]
                if cs:
                    title += f" (C={'/'.join(map(str, cs))})"
            ax.set_title(f"{scene_label(scene)}: {title}", fontsize=9)
    _save(fig, path, _method_handles(methods))
    return dict(colors)


def latent_space(path: Path, entries: list[dict]) -> Colors:
    """PCA of each (scene, method)'s task latents: one row per entry, one scatter per physical
    parameter (colour = the parameter, colour bar named after it; points edged in the method's
    colour), titled with the variance the two components explain.

    ``entries``: ``{"scene", "group", "run", "latents": Latents, "projection": Projection}``.
    """
    colors: Colors = defaultdict(set)
    n_cols = max(max(len(e["latents"].param_names) for e in entries), 1)
    fig = Figure(figsize=(4.0 * n_cols, 3.5 * len(entries) + 0.9), dpi=DPI)
    FigureCanvasAgg(fig)
    methods = set()
    for i, e in enumerate(entries):
        g, lat, proj = e["group"], e["latents"], e["projection"]
        m = g.key.method
        c = method_color(m)
        methods.add(m)
        pc = proj.scores
        seed = "?" if e["run"].seed is None else e["run"].seed
        ev = " · ".join(
            f"PC{k + 1} {v:.1%}" if math.isfinite(v) else f"PC{k + 1} —"
            for k, v in enumerate(proj.explained)
        )
        names = lat.param_names or (None,)
        for j, name in enumerate(names):
            ax = fig.add_subplot(len(entries), n_cols, i * n_cols + j + 1)
            kw = {"s": 26, "edgecolors": c, "linewidths": 0.8}
            if name is None:
                sc = ax.scatter(pc[:, 0], pc[:, 1], color=c, **kw)
            else:
                values = lat.params[:, j]
                sc = ax.scatter(pc[:, 0], pc[:, 1], c=values, cmap=PARAM_CMAP, **kw)
                fig.colorbar(sc, ax=ax, label=name)
            _record(colors, m, sc.get_edgecolor()[0])
            ax.set_xlabel("PC1")
            ax.set_ylabel("PC2")
            ax.set_title(
                f"{scene_label(e['scene'])} · {method_label(m)} (seed {seed})\n{ev} of variance",
                fontsize=9,
            )
            ax.grid(alpha=0.3)
    _save(fig, path, _method_handles(methods))
    return dict(colors)


def _mesh_parts(cells: np.ndarray, node_type: np.ndarray):
    """Object cells [Fo, 3], body cells [Fb, 3] (every vertex of node_type 2 or 3) and the
    [N] bool mask of body nodes."""
    body = (node_type == 2) | (node_type == 3)
    in_body = body[cells].all(axis=1) if cells.size else np.zeros(0, dtype=bool)
    return cells[~in_body], cells[in_body], body


def _limits(points: np.ndarray, pad: float = 0.08) -> np.ndarray:
    """[2, D] lower/upper corner of ``points`` [..., D], padded by ``pad`` of the extent."""
    p = points.reshape(-1, points.shape[-1])
    lo, hi = p.min(axis=0), p.max(axis=0)
    span = np.maximum(hi - lo, 1e-9)
    ext = max(span.max(), 1e-9)
    return np.stack([lo - pad * ext, hi + pad * ext])


def _frame_axes(ax, lim: np.ndarray, dim: int) -> None:
    ax.set_xlim(lim[0, 0], lim[1, 0])
    ax.set_ylim(lim[0, 1], lim[1, 1])
    ax.set_xticks([])
    ax.set_yticks([])
    if dim == 3:
        ax.set_zlim(lim[0, 2], lim[1, 2])
        ax.set_zticks([])
        ax.set_box_aspect(tuple(np.maximum(lim[1] - lim[0], 1e-9)))
        ax.view_init(elev=22, azim=-60)
    else:
        ax.set_aspect("equal")


def _draw_mesh(ax, pos, parts, color, dim: int, under=None):
    """One frame's mesh ``pos`` [N, D]: object cells in ``color``, colliders and rigid
    bodies in the body colour; returns the colour the object was drawn in, read back."""
    obj, body_cells, body = parts
    if dim == 2:
        if under is not None and len(obj):
            ax.triplot(under[:, 0], under[:, 1], obj, color=TRUTH_UNDERLAY_COLOR, lw=0.6)
        if len(obj):
            drawn = ax.triplot(pos[:, 0], pos[:, 1], obj, color=color, lw=0.5)[0].get_color()
        else:
            drawn = ax.scatter(pos[~body, 0], pos[~body, 1], s=2, color=color).get_facecolor()[0]
        if len(body_cells):
            ax.triplot(pos[:, 0], pos[:, 1], body_cells, color=BODY_COLOR, lw=0.5)
        if body.any():
            ax.scatter(pos[body, 0], pos[body, 1], s=2, color=BODY_COLOR, zorder=3)
        return drawn
    # flat colour (no shading) so that the faces keep the method's colour; thin dark edges
    # show the surface's shape
    surf = {"shade": False, "linewidth": 0.1, "edgecolor": "#00000033"}
    if len(obj):
        x, y, z = pos[:, 0], pos[:, 1], pos[:, 2]
        art = ax.plot_trisurf(x, y, z, triangles=obj, color=color, alpha=0.9, **surf)
    else:
        art = ax.scatter(pos[~body, 0], pos[~body, 1], pos[~body, 2], s=2, color=color)
    if len(body_cells):
        ax.plot_trisurf(
            pos[:, 0],
            pos[:, 1],
            pos[:, 2],
            triangles=body_cells,
            color=BODY_COLOR,
            alpha=0.5,
            **surf,
        )
    elif body.any():
        ax.scatter(pos[body, 0], pos[body, 1], pos[body, 2], s=2, color=BODY_COLOR)
    return art.get_facecolor()[0]


def _draw_cloud(ax, pc: np.ndarray, pc_type: np.ndarray, alpha: float = 1.0) -> None:
    """A point cloud [P, D]: object points grey, collider points in the body colour."""
    for t, c in ((0, OBJECT_POINT_COLOR), (1, BODY_COLOR)):
        p = pc[pc_type == t]
        if len(p):
            ax.scatter(*(p[:, k] for k in range(p.shape[1])), s=3, color=c, alpha=alpha, lw=0)


def qualitative(path: Path, scene: str, entries: list[dict], frames: list[int]) -> Colors:
    """Ground truth (top row) and each method's predicted mesh (a row per entry) at
    ``frames``; the first column holds the context point cloud each method was given (the
    first context trajectory at its first observed frame), faded where the method's encoder
    does not read point clouds. 2D scenes: ``triplot`` of the cells (the ground truth faintly
    underneath); 3D scenes: ``plot_trisurf`` with z up. Colliders and rigid bodies (node_type
    2, 3) and collider points are cyan. Each panel gives its frame's MSE.

    ``entries``: ``{"group", "run", "q": Qualitative, "mse": [len(frames)]}``; the ground
    truth is ``entries[0]["q"]`` (the caller keeps only entries of that trajectory).
    """
    colors: Colors = defaultdict(set)
    truth_q = entries[0]["q"]
    dim = truth_q.dim
    parts = _mesh_parts(truth_q.cells, truth_q.node_type)
    lim = _limits(np.concatenate([truth_q.truth.reshape(-1, dim), truth_q.context_pc[0, 0]]))
    n_rows, n_cols = 1 + len(entries), 1 + len(frames)
    fig = Figure(figsize=(2.1 * n_cols, 2.1 * n_rows + 0.8), dpi=DPI)
    FigureCanvasAgg(fig)
    kw = {"projection": "3d"} if dim == 3 else {}

    def panel(i: int, j: int, flat: bool = False):
        return fig.add_subplot(n_rows, n_cols, i * n_cols + j + 1, **({} if flat else kw))

    ax = panel(0, 0, flat=True)  # a caption, not a plot
    ax.axis("off")
    ax.text(
        0.5,
        0.5,
        f"ground truth\n{scene_label(scene)}\ntest task {truth_q.task}, "
        f"trajectory {truth_q.target}\nC = {truth_q.n_context} context traj.",
        ha="center",
        va="center",
        fontsize=8,
        transform=ax.transAxes,
    )
    for j, t in enumerate(frames):
        ax = panel(0, j + 1)
        _draw_mesh(ax, truth_q.truth[t], parts, TRUTH_COLOR, dim)
        _frame_axes(ax, lim, dim)
        ax.set_title(f"frame {t}", fontsize=9)
    methods = set()
    for i, e in enumerate(entries, start=1):
        g, q = e["group"], e["q"]
        m = g.key.method
        c = method_color(m)
        methods.add(m)
        ax = panel(i, 0)
        reads = q.consumes in (None, "points")
        _draw_cloud(ax, q.context_pc[0, 0], q.context_pc_type[0, 0], 1.0 if reads else 0.25)
        _frame_axes(ax, lim, dim)
        seed = "?" if e["run"].seed is None else e["run"].seed
        sub = (
            f"context, frame {int(q.context_frames[0])}"
            if reads and len(q.context_frames)
            else f"cloud not read ({q.consumes})"
            if not reads
            else "context cloud"
        )
        ax.set_title(f"{method_label(m)} (seed {seed})\n{sub}", fontsize=8, color=c)
        for j, t in enumerate(frames):
            ax = panel(i, j + 1)
            pos = q.pred[t]
            if np.isfinite(pos).all():
                under = truth_q.truth[t] if dim == 2 else None
                _record(colors, m, _draw_mesh(ax, pos, parts, c, dim, under=under))
            else:
                ax.text(0.5, 0.5, "non-finite", ha="center", transform=ax.transAxes, fontsize=8)
            _frame_axes(ax, lim, dim)
            mse = e["mse"][j]
            text = "MSE —" if not math.isfinite(mse) else f"MSE {mse:.1e}"
            if dim == 3:
                ax.text2D(0.02, 0.02, text, transform=ax.transAxes, fontsize=6)
            else:
                ax.text(0.02, 0.02, text, transform=ax.transAxes, fontsize=6)
    handles = [Patch(color=TRUTH_COLOR, label="ground truth")]
    handles += _method_handles(methods)
    handles += [
        Patch(color=BODY_COLOR, label="collider / rigid body (node_type 2, 3), collider points"),
        Line2D([], [], marker="o", ls="", color=OBJECT_POINT_COLOR, label="object points"),
    ]
    _save(fig, path, handles)
    return dict(colors)
