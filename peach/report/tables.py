"""The report's Markdown tables (one function per output file, pure: groups in, text out)."""

from __future__ import annotations

import math

from peach.report.groups import Group, Stat
from peach.report.style import (
    augment_label,
    fmt_ms,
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


def _variant_row(g: Group) -> list[str]:
    k = g.key
    return [method_label(k.method), k.aux, augment_label(k.augment), k.size]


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
    order = sort_methods(g.key.method for g in groups)
    groups = sorted(
        groups, key=lambda g: (g.key.scene, order.index(g.key.method), g.key.sort_key())
    )
    out.append(
        md_table(
            ["scene", "method", "aux", "augment", "model size", "C", "seeds", "MSE"],
            [
                [scene_label(g.key.scene)]
                + _variant_row(g)
                + [str(g.max_context), _seeds(g), _stat(g.mse())]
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
                    [method_label(g.key.method), f"aux={g.key.aux}, {g.key.size}"]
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
            title = f"aux loss — {method_label(g0.key.method)}, augment {augment_label(g0.key.augment)}, {g0.key.size}"
        else:
            title = f"augmentation — {method_label(g0.key.method)}, aux={g0.key.aux}, {g0.key.size}"
        out.append(f"## {scene_label(p['scene'])}: {title}\n")
        best = min((g.mse().mean for g in p["groups"] if math.isfinite(g.mse().mean)), default=None)
        rows = []
        for g in p["groups"]:
            v = g.key.aux if p["vary"] == "aux" else f"augment {augment_label(g.key.augment)}"
            s = g.mse()
            rel = f"{s.mean / best:.2f}" if best and math.isfinite(s.mean) else "—"
            rows.append([v, str(g.max_context), _seeds(g), _stat(s), rel])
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
            )
        out.append(md_table(["setting", "C", "seeds", "MSE", "× best"], rows))
    return "\n".join(out)


def speed_accuracy(panels: list[dict]) -> str:
    out = [
        "# Speed against accuracy\n",
        "![speed against accuracy](speed_accuracy.png)\n",
        "Inference time per trajectory = `speed.encode_ms` at the largest measured context size "
        "+ `speed.rollout_ms` (mean ± std over seeds, ms). One point per method and model size; "
        "the Pareto front (no other point is both faster and more accurate) is marked. "
        + STAT_NOTE
        + "\n",
    ]
    for p in panels:
        out.append(f"## {scene_label(p['scene'])}\n")
        fem = p.get("fem_ms")
        if fem:
            out.append(f"FEM generator: {fmt_ms(fem)} ms per trajectory (from `--fem-seconds`).\n")
        front = set(p["front"])
        rows = []
        for i, pt in enumerate(p["points"]):
            g, x, y = pt["group"], pt["x"], pt["y"]
            enc_c = sorted({max(r.encode_ms) for r in g.runs if r.encode_ms})
            row = [
                method_label(g.key.method),
                g.key.size,
                g.key.aux,
                "—" if g.n_params() is None else f"{g.n_params():,}",
                "/".join(map(str, enc_c)),
                fmt_ms(x.mean)
                + (f" ± {fmt_ms(x.std)}" if x.n > 1 and math.isfinite(x.std) else ""),
                _stat(y),
                "yes" if i in front else "",
                ", ".join(g.devices()) or "—",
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
        out.append(md_table(header, rows))
        devices = {d for pt in p["points"] for d in pt["group"].devices()}
        if len(devices) > 1:
            out.append(
                f"**Timings come from different devices ({', '.join(sorted(devices))}); "
                "they are not comparable.**\n"
            )
    return "\n".join(out)


def stability(scenes: list[str], rows: dict[str, list[Group]]) -> str:
    out = [
        "# Rollout stability: error against time step\n",
        "![stability](stability.png)\n",
        "From `test.rollout_mse_per_step` (largest context size). Growth = final-step / "
        "first-step MSE per seed, then mean ± std over seeds. " + STAT_NOTE + "\n",
    ]
    for s in scenes:
        table = []
        for g in rows[s]:
            curve = g.per_step()
            if curve is None:
                continue
            mean, _, n = curve
            table.append(
                [
                    method_label(g.key.method),
                    f"aux={g.key.aux}, {g.key.size}",
                    str(len(mean)),
                    fmt_value(float(mean[0])),
                    fmt_value(float(mean[-1])),
                    _growth(g.growth()),
                ]
            )
        if table:
            out.append(f"## {scene_label(s)}\n")
            out.append(
                md_table(
                    [
                        "method",
                        "variant",
                        "steps",
                        "first-step MSE",
                        "final-step MSE",
                        "growth final/first",
                    ],
                    table,
                )
            )
    return "\n".join(out)


def _growth(s: Stat) -> str:
    if not s.n or not math.isfinite(s.mean):
        return "—"
    text = f"{s.mean:.3g}"
    if s.n > 1 and math.isfinite(s.std):
        text += f" ± {s.std:.2g}"
    return text + f" (n={s.n})"
