"""Build a whole report: collect runs, group them, write each section's table and plot."""

from __future__ import annotations

import math
import re
from collections import Counter
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np

from peach.report import paper, plots, sizing, tables
from peach.report.bench import BenchTiming, load_bench, match_bench
from peach.report.collect import Collection, ReportInputError, collect, shown_path
from peach.report.groups import (
    Group,
    Stat,
    ablation_set,
    group_runs,
    pareto_front,
    primary_groups,
    speed_groups,
)
from peach.report.latents import load_latents, project
from peach.report.qualitative import frame_indices, frame_mse, load_qualitative, rollout_mse
from peach.report.style import augment_label, sort_aux, sort_methods
from peach.report.tto import TTOPoint, load_tto

SECTIONS: dict[str, tuple[str, str]] = {
    "main_results": (
        "Main results",
        "full-rollout MSE at the largest context size per scene and method (bars, log y)",
    ),
    "context_size": ("Context size", "MSE against the number of context trajectories C"),
    "ablations": ("Ablations", "aux-loss settings and augmentation on/off"),
    "speed_accuracy": (
        "Speed vs. accuracy",
        "inference time per trajectory against MSE, Pareto front, FEM reference",
    ),
    "stability": (
        "Stability",
        "rollout error against time step and its growth; MSE under test-time point-cloud "
        "noise and point dropout, fraction of diverged rollouts",
    ),
    "latent_space": (
        "Latent space",
        "PCA of the task latents coloured by each physical parameter; correlation of PC1 "
        "with the parameters",
    ),
    "qualitative": (
        "Qualitative",
        "predicted against ground-truth meshes of one test trajectory at six frames, and the "
        "context point cloud, per method",
    ),
    "paper_comparison": (
        "Ours vs. paper",
        "per scene, PEACH / No Context, PEACH / Oracle, Oracle / No Context, PSTNet, GNN and "
        "MaNGO / PEACH, Oracle (MGN) / Oracle beside the paper's ratios, whether the seeds order them, and "
        "each method's fraction of diverged rollouts",
    ),
    "sizing": (
        "Sizing",
        "MSE against model size per scene and the chosen size: the smallest within "
        f"{100 * sizing.TOLERANCE:.0f} % of the best MSE",
    ),
}
OUTPUT_FILES = [f"{name}.{ext}" for name in SECTIONS for ext in ("md", "png")] + ["index.md"]
# one qualitative figure per scene when the report has several: qualitative_<scene>.png
QUALITATIVE_GLOB = "qualitative_*.png"


def qualitative_file(scene: str, n_scenes: int) -> str:
    """``qualitative.png`` for a report of one scene, else ``qualitative_<scene>.png`` (the
    scene name with every run of other characters than letters and digits as ``_``)."""
    if n_scenes == 1:
        return "qualitative.png"
    return f"qualitative_{re.sub(r'[^A-Za-z0-9]+', '_', scene).strip('_')}.png"


@dataclass
class Section:
    name: str
    written: bool
    reason: str | None = None
    files: list[Path] = field(default_factory=list)
    colors: dict[str, set[str]] = field(default_factory=dict)
    data: dict = field(default_factory=dict)


@dataclass
class Report:
    out: Path
    collection: Collection
    groups: list[Group]
    sections: dict[str, Section]
    files: list[Path]
    warnings: list[str]


def parse_fem_seconds(items) -> dict[str, float]:
    """``["deforming_block=0.31", ...]`` -> ``{"deforming_block": 0.31}``."""
    out = {}
    for item in items or []:
        scene, sep, value = str(item).partition("=")
        try:
            seconds = float(value)
        except ValueError:
            seconds = float("nan")
        if not sep or not scene or not seconds > 0:
            raise ReportInputError(
                f"--fem-seconds expects scene=SECONDS with SECONDS > 0, got {item!r}"
            )
        out[scene] = seconds
    return out


@dataclass
class _Inputs:
    """What every section reads: the grouped runs and the main-results rows per scene."""

    out: Path
    groups: list[Group]
    primary: dict
    scenes: list[str]
    rows: dict[str, list[Group]]
    base_scene: dict[str, str]
    warnings: list[str]


def _written(name: str, inp: _Inputs, data: dict, plot, table: str) -> Section:
    """A written section: ``plot(png)`` draws the figure (returns its colours), ``table`` is
    the Markdown page."""
    sec = Section(name, True, data=data)
    md, png = inp.out / f"{name}.md", inp.out / f"{name}.png"
    sec.colors = plot(png) or {}
    md.write_text(table)
    sec.files = [md, png]
    return sec


def build_report(
    paths,
    out,
    fem_seconds: dict[str, float] | None = None,
    ablation_method: str = "peach",
    bench=None,
    tto=None,
) -> Report:
    """Read the runs under ``paths`` and write the report into folder ``out``.

    ``bench``: ``peach-bench --json`` files or folders; the speed chart takes a group's
    inference time from the bench file of the same model where one exists (``bench.py``).
    ``tto``: ``benchmarks/test_time_optimisation.py --json`` files or folders, drawn as extra
    points of the speed chart (``tto.py``).

    Raises :class:`ReportInputError` for a path that does not exist or holds no metrics file,
    and when no metrics file could be used at all.
    """
    coll = collect(paths)
    if not coll.runs:
        reasons = "; ".join(f"{shown_path(s.path)}: {s.reason}" for s in coll.skipped)
        raise ReportInputError(f"no usable run among {len(coll.skipped)} metrics files ({reasons})")
    try:
        timings = load_bench(bench or [], coll.warnings)
        tto_points = load_tto(tto or [], coll.warnings)
    except FileNotFoundError as exc:
        raise ReportInputError(str(exc)) from exc
    out = Path(out)
    out.mkdir(parents=True, exist_ok=True)
    inp = _inputs(out, coll)
    sections = {
        sec.name: sec
        for sec in (
            _main_results(inp),
            _context_size(inp),
            _ablations(inp, ablation_method),
            _speed_accuracy(inp, dict(fem_seconds or {}), timings, tto_points),
            _stability(inp),
            _latent_space(inp),
            _qualitative_section(out, inp.scenes, inp.rows, inp.groups, inp.warnings),
            _paper_comparison(inp),
            _sizing(inp, ablation_method),
        )
    }
    _remove_stale(out, sections, inp.warnings)
    (out / "index.md").write_text(_index(coll, inp.groups, sections, inp.warnings))
    files = [p for sec in sections.values() for p in sec.files] + [out / "index.md"]
    return Report(out, coll, inp.groups, sections, files, inp.warnings)


def _inputs(out: Path, coll: Collection) -> _Inputs:
    warnings = list(coll.warnings)
    groups = group_runs(coll.runs)
    for g in groups:
        dup = [s for s, k in Counter(g.seeds).items() if k > 1 and s is not None]
        if dup:
            warnings.append(
                f"group {g.key.scene}/{g.key.method} ({g.label()}) has repeated seeds {dup}: "
                "each run counts as one replicate"
            )
    primary = primary_groups(groups)
    scenes = sorted({g.key.scene for g in groups})
    rows = {
        s: [primary[(s, m)] for m in sort_methods(m for (sc, m) in primary if sc == s)]
        for s in scenes
    }
    base_scene = {r.scene: r.base_scene for r in coll.runs}
    return _Inputs(out, groups, primary, scenes, rows, base_scene, warnings)


def _main_results(inp: _Inputs) -> Section:
    return _written(
        "main_results",
        inp,
        {"scenes": inp.scenes, "rows": inp.rows},
        lambda png: plots.main_results(png, inp.scenes, inp.rows),
        tables.main_results(inp.scenes, inp.rows, inp.groups),
    )


def _context_size(inp: _Inputs) -> Section:
    scenes = [s for s in inp.scenes if any(len(g.contexts) >= 2 for g in inp.rows[s])]
    if not scenes:
        return Section("context_size", False, "every run was tested at a single context size")
    return _written(
        "context_size",
        inp,
        {"scenes": scenes},
        lambda png: plots.context_size(png, scenes, inp.rows),
        tables.context_size(scenes, inp.rows),
    )


def _ablations(inp: _Inputs, method: str) -> Section:
    panels = []
    for s in inp.scenes:
        mine = [g for g in inp.groups if g.key.scene == s and g.key.method == method]
        home = inp.primary.get((s, method))
        refs = [inp.primary[(s, m)] for m in ("oracle", "no_context") if (s, m) in inp.primary]
        aux_set = ablation_set(mine, home, "aux")
        if aux_set:
            order = sort_aux(g.key.aux for g in aux_set)
            aux_set.sort(key=lambda g: order.index(g.key.aux))
            panels.append({"scene": s, "vary": "aux", "groups": aux_set, "refs": refs})
        aug_set = ablation_set(mine, home, "augment")
        if aug_set:
            aug_set.sort(key=lambda g: g.key.augment)  # off, on
            panels.append({"scene": s, "vary": "augment", "groups": aug_set, "refs": refs})
    if not panels:
        return Section(
            "ablations",
            False,
            f"no scene has {method!r} runs that differ only in the aux setting "
            "(none/sdf/param/both) or only in augmentation on/off",
        )
    return _written(
        "ablations",
        inp,
        {"panels": panels},
        lambda png: plots.ablations(png, panels),
        tables.ablations(panels),
    )


def _speed_accuracy(
    inp: _Inputs,
    fem_seconds: dict[str, float],
    timings: list[BenchTiming],
    tto: list[TTOPoint] = (),
) -> Section:
    def bench_for(g) -> BenchTiming | None:
        parts = {r.n_params_parts for r in g.runs if r.n_params_parts}
        scenes = {r.base_scene for r in g.runs}
        if len(parts) != 1 or len(scenes) != 1:
            return None
        return match_bench(timings, scenes.pop(), g.key.method, parts.pop())

    sg = speed_groups(
        inp.groups, timed=lambda g: g.inference_ms().n > 0 or bench_for(g) is not None
    )
    panels = []
    for s in inp.scenes:
        pts = [g for (sc, _, _), g in sg.items() if sc == s]
        if not pts:
            continue
        order = sort_methods(g.key.method for g in pts)
        pts.sort(key=lambda g: (order.index(g.key.method), g.key.size))
        points = []
        for g in pts:
            b = bench_for(g)
            x = g.inference_ms() if b is None else Stat(b.inference_ms, math.nan, 1, ())
            points.append({"group": g, "x": x, "y": g.mse(), "bench": b})
        fem = fem_seconds.get(s, fem_seconds.get(inp.base_scene.get(s, s)))
        bench_fem = [p["bench"].fem_ms for p in points if p["bench"] and p["bench"].fem_ms]
        fem_source = None
        if fem is None and bench_fem:
            fem, fem_source = float(np.median(bench_fem)) / 1e3, "the `peach-bench` files"
        panels.append(
            {
                "scene": s,
                "points": points,
                "front": pareto_front([(p["x"].mean, p["y"].mean) for p in points]),
                "fem_ms": None if fem is None else fem * 1e3,
                "fem_source": fem_source,
                "tto": [t for t in tto if t.scene == inp.base_scene.get(s, s)],
            }
        )
    known = set(inp.scenes) | set(inp.base_scene.values())
    for t in tto:
        if t.scene not in known:
            inp.warnings.append(f"--tto {t.path.name}: scene {t.scene!r} has no run")
    for s in sorted(set(fem_seconds) - known):
        inp.warnings.append(f"--fem-seconds names scene {s!r}, which no run has")
    if not panels:
        return Section("speed_accuracy", False, "no run has speed.encode_ms and speed.rollout_ms")
    sizes = sorted({g.key.size for g in inp.groups})
    return _written(
        "speed_accuracy",
        inp,
        {"panels": panels},
        lambda png: plots.speed_accuracy(png, panels, sizes),
        tables.speed_accuracy(panels),
    )


def _paper_comparison(inp: _Inputs) -> Section:
    panels = []
    for s in inp.scenes:
        if s not in paper.PAPER_MSE:
            continue
        by_m = {g.key.method: g for g in inp.rows[s]}
        ratios = [
            paper.ratio(s, by_m.get(a), by_m.get(b), (a, b))
            for a, b in paper.RATIOS
            if a in by_m and b in by_m
        ]
        if not ratios:
            continue
        diverged = [(g.key.method, d) for g in inp.rows[s] if (d := g.diverged()).n]
        panels.append({"scene": s, "ratios": ratios, "diverged": diverged})
    if not panels:
        return Section(
            "paper_comparison",
            False,
            f"no scene of the paper ({', '.join(paper.PAPER_MSE)}) has runs of two methods "
            "that one of its ratios compares",
        )
    return _written(
        "paper_comparison",
        inp,
        {"panels": panels},
        lambda png: plots.paper_comparison(png, panels),
        tables.paper_comparison(panels),
    )


def _stability(inp: _Inputs) -> Section:
    rows = {
        s: [g for g in inp.rows[s] if g.per_step() is not None or g.stability_runs()]
        for s in inp.scenes
    }
    scenes = [s for s in inp.scenes if rows[s]]
    if not scenes:
        return Section("stability", False, "no run has test.rollout_mse_per_step or stability")
    return _written(
        "stability",
        inp,
        {"scenes": scenes, "rows": rows},
        lambda png: plots.stability(png, scenes, rows),
        tables.stability(scenes, rows),
    )


def _latent_space(inp: _Inputs) -> Section:
    """The first seed with a latents file per (scene, method)."""
    entries, not_used = [], []
    for s in inp.scenes:
        for home in inp.rows[s]:
            others = [g for g in inp.groups if g.key.scene == s and g.key.method == home.key.method]
            g = next((g for g in [home, *others] if g.latents_run() is not None), None)
            if g is None:
                continue
            run = g.latents_run()
            lat = load_latents(run.latents_path)
            if isinstance(lat, str):
                msg = f"`{shown_path(run.latents_path)}` ({s}/{g.key.method}): {lat}"
                not_used.append(msg)
                inp.warnings.append(f"latents file {msg}; left out of latent_space")
                continue
            entries.append(
                {
                    "scene": s,
                    "group": g,
                    "run": run,
                    "run_shown": shown_path(run.latents_path),
                    "latents": lat,
                    "projection": project(lat),
                }
            )
    if entries:
        return _written(
            "latent_space",
            inp,
            {"entries": entries},
            lambda png: plots.latent_space(png, entries),
            tables.latent_space(entries, not_used),
        )
    if not_used:
        return Section("latent_space", False, "no latents.npz could be used (see Notes)")
    return Section(
        "latent_space",
        False,
        "no run has a latents.npz (only runs of methods with a latent write one)",
    )


def _sizing(inp: _Inputs, method: str) -> Section:
    """The smallest model of ``method`` within the tolerance of the best, per scene."""
    choices = sizing.sizing_choices(inp.groups, method=method)
    if not choices:
        return Section("sizing", False, f"no scene has {method} runs at two or more model sizes")
    return _written(
        "sizing",
        inp,
        {"choices": choices},
        lambda png: sizing.plot(png, choices),
        "# Sizing\n\n" + sizing.table(choices),
    )


def _remove_stale(out: Path, sections: dict[str, Section], warnings: list[str]) -> None:
    """Outputs of an earlier report in the same folder that this one did not write."""
    written = {p.name for sec in sections.values() for p in sec.files} | {"index.md"}
    names = OUTPUT_FILES + sorted(p.name for p in out.glob(QUALITATIVE_GLOB))
    for name in names:
        stale = out / name
        if name not in written and stale.is_file():
            stale.unlink()
            warnings.append(f"removed {name} left in {shown_path(out)} by an earlier report")


def _qualitative_section(out: Path, scenes, rows, groups, warnings: list[str]) -> Section:
    """One figure per scene: ground truth and every method's rollout of one test trajectory.

    Per (scene, method) the group of the main results, else another group of the method,
    that has a ``qualitative.npz`` (its first seed). The first usable file gives the ground
    truth; a run that wrote another trajectory (another dataset) is listed, not drawn.
    """
    panels, not_used, absent = [], [], {}
    for s in scenes:
        entries = []
        for home in rows[s]:
            others = [g for g in groups if g.key.scene == s and g.key.method == home.key.method]
            g = next((g for g in [home, *others] if g.qualitative_run() is not None), None)
            if g is None:
                absent.setdefault(s, []).append(home.key.method)
                continue
            run = g.qualitative_run()
            q = load_qualitative(run.qualitative_path)
            where = f"`{shown_path(run.qualitative_path)}` ({s}/{g.key.method})"
            if isinstance(q, str):
                not_used.append(f"{where}: {q}")
                warnings.append(f"qualitative file {where}: {q}; left out of qualitative")
                continue
            if entries and not entries[0]["q"].same_trajectory(q):
                q0 = entries[0]["q"]
                msg = (
                    f"{where}: holds another test trajectory (task {q.task}, target {q.target}, "
                    f"shape {q.truth.shape}) than the one drawn (task {q0.task}, target "
                    f"{q0.target}, shape {q0.truth.shape}); trained on another dataset?"
                )
                not_used.append(msg)
                warnings.append(f"qualitative file {msg}; left out of qualitative")
                continue
            entries.append(
                {"group": g, "run": run, "run_shown": shown_path(run.qualitative_path), "q": q}
            )
        if entries:
            frames = frame_indices(entries[0]["q"].n_frames)
            for e in entries:
                e["mse"] = frame_mse(e["q"], frames)
                e["rollout"] = rollout_mse(e["q"])
            panels.append({"scene": s, "entries": entries, "frames": frames})
    if not panels:
        reason = (
            "no qualitative.npz could be used (see Notes)"
            if not_used
            else "no run has a qualitative.npz"
        )
        return Section("qualitative", False, reason)
    sec = Section("qualitative", True, data={"panels": panels})
    for p in panels:
        p["file"] = qualitative_file(p["scene"], len(panels))
        for m, cols in plots.qualitative(
            out / p["file"], p["scene"], p["entries"], p["frames"]
        ).items():
            sec.colors.setdefault(m, set()).update(cols)
        sec.files.append(out / p["file"])
    drawn = {p["scene"] for p in panels}
    not_used += [
        f"{s}: {', '.join(ms)} — no run has a qualitative.npz"
        for s, ms in absent.items()
        if s in drawn
    ]
    (out / "qualitative.md").write_text(tables.qualitative(panels, not_used))
    sec.files.insert(0, out / "qualitative.md")
    return sec


def _index(coll: Collection, groups: list[Group], sections: dict[str, Section], warnings) -> str:
    n_files = len(coll.runs) + len(coll.skipped)
    out = [
        "# peach report\n",
        f"{len(coll.runs)} runs read in {len(groups)} groups (scene, method, aux, augment, "
        f"model size, training steps, any other differing config setting; seeds are the "
        f"replicates) from {n_files} metrics files; "
        f"{len(coll.skipped)} skipped.\n",
        "## Outputs\n",
    ]
    for name, sec in sections.items():
        title, what = SECTIONS[name]
        if sec.written:
            pngs = [p.name for p in sec.files if p.suffix == ".png"]
            plots_ = ", ".join(
                f"[plot]({f})" if len(pngs) == 1 else f"[{f.removesuffix('.png')}]({f})"
                for f in pngs
            )
            out.append(f"- [{title}]({name}.md) ({plots_}): {what}.")
        else:
            out.append(f"- {title}: not written — {sec.reason}.")
    out.append("\n## Inputs\n")
    out += [f"- `{shown_path(p)}`" for p in coll.inputs]
    out.append(f"\n## Runs read ({len(coll.runs)})\n")
    rows = [
        [
            f"`{shown_path(r.metrics_path)}`",
            r.scene,
            r.method,
            r.aux,
            augment_label(r.augment),
            r.size,
            "?" if r.steps is None else str(r.steps),
            "?" if r.seed is None else str(r.seed),
            r.experiment or "—",
        ]
        for r in sorted(coll.runs, key=lambda r: (r.key.sort_key(), r.seed is None, r.seed or 0))
    ]
    out.append(
        tables.md_table(
            [
                "metrics file",
                "scene",
                "method",
                "aux",
                "augment",
                "model size",
                "steps",
                "seed",
                "experiment",
            ],
            rows,
        )
    )
    out.append(f"\n## Skipped ({len(coll.skipped)})\n")
    if coll.skipped:
        out.append(
            tables.md_table(
                ["metrics file", "reason"],
                [[f"`{shown_path(s.path)}`", s.reason.replace("|", "\\|")] for s in coll.skipped],
            )
        )
    else:
        out.append("None.\n")
    if warnings:
        out.append("\n## Notes\n")
        out += [f"- {w}" for w in warnings]
    return "\n".join(out) + "\n"
