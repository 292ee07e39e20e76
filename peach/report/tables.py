"""The report's Markdown tables (one function per output file, pure: groups in, text out)."""

from __future__ import annotations

import math

from peach.report.groups import Group, Stat
from peach.report.paper import Ratio, fmt_fold, paper_aux_relative
from peach.report.style import (
    augment_label,
    fmt_level,
    fmt_ms,
    fmt_ratio,
    fmt_stat,
    fmt_value,
    method_label,
    scene_label,
    sort_methods,
)

STAT_NOTE = (
    "Cells are mean ± sample standard deviation (ddof=1) over seeds, n = number of seeds "
    "(runs); n=1 shows no spread. MSE is on normalised coordinates: compare within a scene."
)


def md_table(header: list[str], rows: list[list[str]]) -> str:
    lines = ["| " + " | ".join(header) + " |", "|" + "---|" * len(header)]
    lines += ["| " + " | ".join(r) + " |" for r in rows]
    return "\n".join(lines) + "\n"


def _stat(s: Stat) -> str:
    return fmt_stat(s.mean, s.std, s.n) if s.n else "—"


def _seeds(g: Group) -> str:
    return ", ".join("?" if s is None else str(s) for s in g.seeds)


def _p2m(g: Group) -> str:
    s = g.point_to_mesh()
    return _stat(s) if s.n else "—"


def _variant_row(g: Group) -> list[str]:
    k = g.key
    return [method_label(k.method), k.aux, augment_label(k.augment), g.size_text]


def main_results(scenes: list[str], rows: dict[str, list[Group]], groups: list[Group]) -> str:
    methods = sort_methods({g.key.method for s in scenes for g in rows[s]})
    out = [
        "# Main results: full-rollout MSE at the largest context size\n",
        "![main results](main_results.png)\n",
        STAT_NOTE + " Each cell uses the largest context size C that all runs of the group were "
        "tested at (see the variant table).\n",
    ]
    table = []
    for s in scenes:
        by_m = {g.key.method: g for g in rows[s]}
        table.append(
            [scene_label(s)] + [_stat(by_m[m].mse()) if m in by_m else "—" for m in methods]
        )
    out.append(md_table(["scene"] + [method_label(m) for m in methods], table))
    out.append("\n## Variant shown per scene and method\n")
    out.append(
        "Where a method has several groups, the bar shows its default aux setting "
        "(conf/method), augmentation on, the model size most methods of the scene share, "
        "then the most seeds.\n"
    )
    out.append(
        md_table(
            ["scene", "method", "aux", "augment", "model size", "C", "seeds"],
            [
                [scene_label(s)] + _variant_row(g) + [str(g.max_context), _seeds(g)]
                for s in scenes
                for g in rows[s]
            ],
        )
    )
    out.append("\n## All groups\n")
    out.append(
        "point-to-mesh: mean distance from the test targets' observed object points to the "
        "predicted surface at the largest context, in the normalised units of the MSE "
        "(metrics.json `test.point_to_mesh`; — for runs that did not measure it).\n"
    )
    order = sort_methods(g.key.method for g in groups)
    groups = sorted(
        groups, key=lambda g: (g.key.scene, order.index(g.key.method), g.key.sort_key())
    )
    out.append(
        md_table(
            [
                "scene",
                "method",
                "aux",
                "augment",
                "model size",
                "C",
                "seeds",
                "MSE",
                "point-to-mesh",
            ],
            [
                [scene_label(g.key.scene)]
                + _variant_row(g)
                + [str(g.max_context), _seeds(g), _stat(g.mse()), _p2m(g)]
                for g in groups
            ],
        )
    )
    return "\n".join(out)


def context_size(scenes: list[str], rows: dict[str, list[Group]]) -> str:
    out = [
        "# Full-rollout MSE against context size C\n",
        "![context size](context_size.png)\n",
        STAT_NOTE + "\n",
    ]
    for s in scenes:
        cs = sorted({c for g in rows[s] for c in g.contexts})
        out.append(f"## {scene_label(s)}\n")
        out.append(
            md_table(
                ["method", "variant"] + [f"C={c}" for c in cs],
                [
                    [method_label(g.key.method), f"aux={g.key.aux}, {g.size_text}"]
                    + [_stat(g.mse(c)) if c in g.contexts else "—" for c in cs]
                    for g in rows[s]
                ],
            )
        )
    return "\n".join(out)


def ablations(panels: list[dict]) -> str:
    out = [
        "# Ablations: aux losses and point-cloud augmentation\n",
        "![ablations](ablations.png)\n",
        STAT_NOTE + " Groups in one table differ only in the ablated setting. Reference rows "
        "(Oracle, No Context) are the scene's main-results groups, drawn as horizontal lines.\n",
    ]
    for p in panels:
        g0 = p["groups"][0]
        if p["vary"] == "aux":
            title = f"aux loss — {method_label(g0.key.method)}, augment {augment_label(g0.key.augment)}, {g0.size_text}"
        else:
            title = (
                f"augmentation — {method_label(g0.key.method)}, aux={g0.key.aux}, {g0.size_text}"
            )
        out.append(f"## {scene_label(p['scene'])}: {title}\n")
        best = min((g.mse().mean for g in p["groups"] if math.isfinite(g.mse().mean)), default=None)
        paper = (
            paper_aux_relative(p["scene"], [g.key.aux for g in p["groups"]])
            if p["vary"] == "aux"
            else {}
        )
        rows = []
        for g in p["groups"]:
            v = g.key.aux if p["vary"] == "aux" else f"augment {augment_label(g.key.augment)}"
            s = g.mse()
            rel = f"{s.mean / best:.2f}" if best and math.isfinite(s.mean) else "—"
            row = [v, str(g.max_context), _seeds(g), _stat(s), rel]
            if paper:
                row.append(f"{paper[v]:.2f}" if v in paper else "—")
            rows.append(row)
        for ref in p["refs"]:
            rows.append(
                [
                    f"*{method_label(ref.key.method)}* (reference)",
                    str(ref.max_context),
                    _seeds(ref),
                    _stat(ref.mse()),
                    f"{ref.mse().mean / best:.2f}"
                    if best and math.isfinite(ref.mse().mean)
                    else "—",
                ]
                + (["—"] if paper else [])
            )
        header = ["setting", "C", "seeds", "MSE", "× best"] + (["paper × best"] if paper else [])
        out.append(md_table(header, rows))
        if paper:
            out.append(
                "\n*paper × best*: the paper's ablation MSE of the setting over the best of the "
                "settings measured here.\n"
            )
    return "\n".join(out)


def speed_accuracy(panels: list[dict]) -> str:
    out = [
        "# Speed against accuracy\n",
        "![speed against accuracy](speed_accuracy.png)\n",
        "Inference time per trajectory = encoding the largest measured context size + one "
        "rollout (ms). Where a `peach-bench` file of the same model was given (`--bench`; same "
        "scene, method and parameter counts), the time is that quiet benchmark's (device "
        "column: `peach-bench`); otherwise it is the runs' own `speed.encode_ms` + "
        "`speed.rollout_ms` (mean ± std over seeds), measured after training, possibly while "
        "other runs shared the cores. One point per method and model size; the Pareto front "
        "(no other point is both faster and more accurate) is marked. Test-time optimisation "
        "(`--tto`, a star) is the time to fit one task's material plus one rollout, from "
        "the benchmark's own run. " + STAT_NOTE + "\n",
    ]
    for p in panels:
        out.append(f"## {scene_label(p['scene'])}\n")
        fem = p.get("fem_ms")
        if fem:
            src = p.get("fem_source") or "`--fem-seconds`"
            out.append(f"FEM generator: {fmt_ms(fem)} ms per trajectory (from {src}).\n")
        front = set(p["front"])
        rows = []
        for i, pt in enumerate(p["points"]):
            g, x, y = pt["group"], pt["x"], pt["y"]
            enc_c = sorted({max(r.encode_ms) for r in g.runs if r.encode_ms})
            row = [
                method_label(g.key.method),
                g.size_text,
                g.key.aux,
                "—" if g.n_params() is None else f"{g.n_params():,}",
                "/".join(map(str, enc_c)),
                fmt_ms(x.mean)
                + (f" ± {fmt_ms(x.std)}" if x.n > 1 and math.isfinite(x.std) else ""),
                _stat(y),
                "yes" if i in front else "",
                pt["bench"].label if pt.get("bench") else (", ".join(g.devices()) or "—"),
            ]
            if fem:
                row.append(f"{fem / x.mean:.3g}×" if x.mean > 0 else "—")
            rows.append(row)
        header = [
            "method",
            "model size",
            "aux",
            "params",
            "encode C",
            "time (ms)",
            "MSE",
            "Pareto",
            "device",
        ]
        if fem:
            header.append("speed-up vs FEM")
        for t in p.get("tto", ()):
            row = [
                f"TTO on {method_label(t.method)}'s simulator",
                "",
                "",
                "",
                "",
                fmt_ms(t.inference_ms),
                f"{t.mse:.3g}",
                "",
                f"`{t.path.name}` ({t.iters} steps, init {t.init})",
            ]
            if fem:
                row.append(f"{fem / t.inference_ms:.3g}×" if t.inference_ms > 0 else "—")
            rows.append(row)
        out.append(md_table(header, rows))
        used = sorted({pt["bench"].path.name for pt in p["points"] if pt.get("bench")})
        if used:
            out.append("Bench files: " + ", ".join(f"`{u}`" for u in used) + ".\n")
        devices = {d for pt in p["points"] if not pt.get("bench") for d in pt["group"].devices()}
        if len(devices) > 1:
            out.append(
                f"**Timings come from different devices ({', '.join(sorted(devices))}); "
                "they are not comparable.**\n"
            )
    return "\n".join(out)


ROBUSTNESS_TABLES = {
    "noise": ("MSE under test-time point-cloud noise", "σ="),
    "dropout": ("MSE under point dropout", "drop "),
}


def _any_stability(scenes: list[str], rows: dict[str, list[Group]]) -> bool:
    return any(g.stability_runs() for s in scenes for g in rows[s])


def _stability_note(scenes: list[str], rows: dict[str, list[Group]]) -> str:
    runs = [r for s in scenes for g in rows[s] for r in g.stability_runs()]
    cs = sorted({r.stability.context_size for r in runs if r.stability.context_size})
    fs = sorted({r.stability.diverge_factor for r in runs if r.stability.diverge_factor})
    c = f"C={'/'.join(map(str, cs))}" if cs else "the largest context size"
    f = "/".join(f"{x:g}" for x in fs) if fs else "diverge_factor"
    return (
        f"Noise, dropout and divergence from `stability` in metrics.json ({c}): full-rollout "
        "test MSE when the context point clouds get Gaussian noise of the given std (normalised "
        "units) or lose the given fraction of their points (mean ± std over seeds; a method "
        "whose encoder reads no point cloud shows its clean MSE at every level). Diverged = "
        f"fraction of clean test rollouts that are non-finite or have an MSE above {f}× that "
        "of staying at the initial state, mean ± std over seeds. Runs without `stability` show "
        "—."
    )


def stability(scenes: list[str], rows: dict[str, list[Group]]) -> str:
    out = [
        "# Rollout stability: error against time step\n",
        "![stability](stability.png)\n",
        "From `test.rollout_mse_per_step` (largest context size). Growth = final-step / "
        "first-step MSE per seed, then mean ± std over seeds. " + STAT_NOTE + "\n",
    ]
    if _any_stability(scenes, rows):
        out.append(_stability_note(scenes, rows) + "\n")
    for s in scenes:
        groups = [g for g in rows[s] if g.per_step() is not None or g.stability_runs()]
        show_div = any(g.diverged().n for g in groups)
        table = []
        for g in groups:
            curve = g.per_step()
            if curve is None:
                row = ["—"] * 4
            else:
                mean, _, n = curve
                row = [
                    str(len(mean)),
                    fmt_value(float(mean[0])),
                    fmt_value(float(mean[-1])),
                    _growth(g.growth()),
                ]
            row = [method_label(g.key.method), f"aux={g.key.aux}, {g.size_text}"] + row
            if show_div:
                d = g.diverged()
                row.append(fmt_ratio(d.mean, d.std, d.n))
            table.append(row)
        if table:
            out.append(f"## {scene_label(s)}\n")
            header = [
                "method",
                "variant",
                "steps",
                "first-step MSE",
                "final-step MSE",
                "growth final/first",
            ]
            if show_div:
                header.append("diverged fraction")
            out.append(md_table(header, table))
        for kind, (title, prefix) in ROBUSTNESS_TABLES.items():
            curves = [(g, g.robustness(kind)) for g in groups]
            curves = [(g, c) for g, c in curves if c is not None]
            if not curves:
                continue
            levels = sorted({x for _, (xs, _) in curves for x in xs})
            out.append(f"### {scene_label(s)}: {title}\n")
            out.append(
                md_table(
                    ["method", "variant"] + [prefix + fmt_level(x) for x in levels],
                    [
                        [method_label(g.key.method), f"aux={g.key.aux}, {g.size_text}"]
                        + [_stat(dict(zip(xs, st, strict=True)).get(x, _NONE)) for x in levels]
                        for g, (xs, st) in curves
                    ],
                )
            )
    return "\n".join(out)


_NONE = Stat(math.nan, math.nan, 0)


def _growth(s: Stat) -> str:
    return fmt_ratio(s.mean, s.std, s.n)


def latent_space(entries: list[dict], skipped: list[str]) -> str:
    """PCA of the task latents per (scene, method); ``entries`` as for the plot, each with
    ``"run_shown"`` (the latents file as shown to the reader)."""
    out = [
        "# Latent space: PCA of the task latents\n",
        "![latent space](latent_space.png)\n",
        "One run per scene and method: the first seed with a `latents.npz` of the group shown "
        "in the main results or, where no run of that group has one, of another group of the "
        "same method (the variant column says which; the run is named). Its latents (one "
        "aggregated latent "
        "per test task, from the largest context size) are centred and projected onto their "
        "two principal components (numpy SVD). Explained = fraction of the latents' variance "
        "per component; corr(PC1, p) = |Pearson r| of the first component with the task's raw "
        "physical parameter p (1: PC1 encodes p linearly; absolute because the sign of a "
        "component is arbitrary); spread = the latents' std over tasks / their RMS (below "
        "1e-3 the latent is one constant and the PCA describes noise the simulator cannot "
        "use). One seed only: no spread over seeds.\n",
    ]
    for s in sorted({e["scene"] for e in entries}):
        mine = [e for e in entries if e["scene"] == s]
        names = list(dict.fromkeys(n for e in mine for n in e["latents"].param_names))
        rows = []
        for e in mine:
            g, lat, proj = e["group"], e["latents"], e["projection"]
            corr = dict(zip(lat.param_names, proj.pc1_corr, strict=True))
            rows.append(
                [
                    method_label(g.key.method),
                    f"aux={g.key.aux}, {g.size_text}",
                    "?" if e["run"].seed is None else str(e["run"].seed),
                    f"`{e['run_shown']}`",
                    str(lat.n_tasks),
                    str(lat.dim),
                    _pct(proj.explained[0]),
                    _pct(proj.explained[1]),
                    "—" if e["run"].latent_spread is None else f"{e['run'].latent_spread:.1e}",
                ]
                + [_corr(corr.get(n, math.nan)) for n in names]
            )
        out.append(f"## {scene_label(s)}\n")
        out.append(
            md_table(
                ["method", "variant", "seed", "run", "tasks", "latent dim"]
                + ["explained PC1", "explained PC2", "spread"]
                + [f"corr(PC1, {n})" for n in names],
                rows,
            )
        )
    if skipped:
        out.append("\n## Latents not used\n")
        out += [f"- {w}" for w in skipped]
        out.append("")
    return "\n".join(out)


def _pct(x: float) -> str:
    return f"{x:.1%}" if math.isfinite(x) else "—"


def _corr(x: float) -> str:
    return f"{x:.3f}" if math.isfinite(x) else "—"


def qualitative(panels: list[dict], skipped: list[str]) -> str:
    """The runs and test trajectory drawn per scene and each row's per-frame MSE.

    ``panels``: ``{"scene", "file" (the PNG's name), "frames", "entries": [{"group", "run",
    "run_shown", "q": Qualitative, "mse": [frames], "rollout": float}]}``.
    """
    out = [
        "# Qualitative: predicted against ground-truth meshes\n",
        "One test trajectory per scene: the first evaluation episode at the largest context "
        "size (test task 0, its first target trajectory), as each run wrote it to "
        "`qualitative.npz` at the end of training. One row per method (the first seed with the "
        "file of the group shown in the main results or, where no run of that group has one, of "
        "another group of the same method; the run is named below) under the "
        "ground truth; six frames spread over the trajectory (0, (T-1)/5, ..., T-1); the first "
        "column is the context point cloud the method was given (the first context trajectory "
        "at its first observed frame; object points grey, collider points cyan), faded for "
        "methods whose encoder reads no point cloud. Colliders and rigid bodies (node_type 2 "
        "and 3) are cyan; in 2D the ground truth is drawn faintly under each prediction; 3D "
        "scenes are drawn as surfaces with z up. MSE = mean squared error of the predicted "
        "nodes (node_type 0 and 3) at that frame, in normalised units (world units / the "
        "run's `pos_scale`, as in metrics.json; `world²` where the file has no scale); "
        "'sample MSE' is this trajectory's full-rollout MSE (frames 1..T-1). One sample of "
        "one seed: an illustration, not a statistic.\n",
    ]
    for p in panels:
        q0 = p["entries"][0]["q"]
        frames = p["frames"]
        out.append(f"## {scene_label(p['scene'])}\n")
        out.append(f"![qualitative {scene_label(p['scene'])}]({p['file']})\n")
        ctx = ", ".join(map(str, q0.context_frames.tolist()))
        out.append(
            f"Test task {q0.task}, target trajectory {q0.target}; {q0.n_frames} frames, "
            f"{q0.truth.shape[1]} nodes, D = {q0.dim}; C = {q0.n_context} context "
            f"trajectories observed at frames {ctx}. Frames drawn: "
            f"{', '.join(map(str, frames))}.\n"
        )
        rows = []
        for e in p["entries"]:
            g, q = e["group"], e["q"]
            rows.append(
                [
                    method_label(g.key.method),
                    f"aux={g.key.aux}, {g.size_text}",
                    "?" if e["run"].seed is None else str(e["run"].seed),
                    f"`{e['run_shown']}`",
                    q.consumes or "?",
                    "normalised" if q.pos_scale else "world²",
                ]
                + [fmt_value(float(v)) for v in e["mse"]]
                + [fmt_value(e["rollout"])]
            )
        out.append(
            md_table(
                ["method", "variant", "seed", "run", "encoder reads", "units"]
                + [f"MSE t={t}" for t in frames]
                + ["sample MSE"],
                rows,
            )
        )
    if skipped:
        out.append("\n## Not drawn\n")
        out += [f"- {w}" for w in skipped]
        out.append("")
    return "\n".join(out)


_ORDER_TEXT = {"below": "below", "above": "above", "overlap": "overlap: not ordered"}


def _ratio_cell(r: Ratio) -> str:
    if r.n > 1:
        return f"{fmt_fold(r.mean)} ({fmt_fold(r.low)} to {fmt_fold(r.high)}, n={r.n})"
    return f"{fmt_fold(r.mean)} (n={r.n})" if r.n else fmt_fold(r.mean)


def _order_cell(r: Ratio) -> str:
    if r.context is None:
        return "—"
    if r.n < 2:
        return "one seed"
    text = _ORDER_TEXT[r.order]
    if r.order != "overlap" and r.paper_order is not None:
        text += ", as in the paper" if r.order == r.paper_order else ", the paper's reversed"
    return text


def paper_comparison(panels: list[dict]) -> str:
    out = [
        "# Ours against the paper: ratios of full-rollout MSE\n",
        "![ours vs paper](paper_comparison.png)\n",
        "Each ratio divides the two methods' mean MSE over seeds at the largest context size "
        "both were tested at; in brackets the smallest and largest ratio of a single seed "
        "(over the seeds both have). The paper's column is its main table's (C = 8, mean of "
        "4 seeds). MSE is on each dataset's normalised coordinates, so only ratios compare "
        "across the two. Order: the numerator's seed range lies below or above the "
        "denominator's, or the ranges overlap (not ordered).\n",
    ]
    for p in panels:
        out.append(f"## {scene_label(p['scene'])}\n")
        out.append(
            md_table(
                ["ratio", "C", "ours", "paper", "order (ours)"],
                [
                    [
                        f"{method_label(r.num)} / {method_label(r.den)}",
                        "—" if r.context is None else str(r.context),
                        _ratio_cell(r),
                        fmt_fold(r.paper),
                        _order_cell(r),
                    ]
                    for r in p["ratios"]
                ],
            )
        )
        if p["diverged"]:
            out.append(
                "\nFraction of clean test rollouts that diverged (the stability section's "
                "definition), mean ± std over seeds:\n"
            )
            out.append(
                md_table(
                    ["method", "diverged fraction"],
                    [[method_label(m), fmt_ratio(d.mean, d.std, d.n)] for m, d in p["diverged"]],
                )
            )
    return "\n".join(out)
