"""The Trampoline's coarse `small` sheet against the full 25 x 25 sheet, drop by drop.

    python benchmarks/trampoline_mesh_convergence.py [--draws 8] [--grids 25 13] [--seed 11]

Each draw takes the parameters of the `small` preset's distribution (balls from its minimum
diameter) and one drop point, and simulates it on every grid with the `small` preset's
42-node ball. For each coarser grid it prints, against the first (finest) one: the largest
distance between the two ball-centre paths over the 25 frames, as a fraction of the ball's
descent in the window; the deepest point of the sheet on both; and the FEM wall time of each.
Prints a Markdown table.
"""

from __future__ import annotations

import argparse
import time

import numpy as np

from peach_plugins.scenes.trampoline import Trampoline
from peach_plugins.scenes.trampoline.physics import simulate_trampoline


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--draws", type=int, default=8)
    ap.add_argument("--grids", type=int, nargs="+", default=[25, 13])
    ap.add_argument("--seed", type=int, default=11)
    a = ap.parse_args()
    scene = Trampoline()
    preset = scene.preset("small")
    subdivisions = int(preset.options.get("ball_subdivisions", 2))
    rng = np.random.default_rng(a.seed)
    print(
        "| ball (mm, g) | E (MPa) | grid | ball path: largest gap / descent | deepest sheet point (mm): grid / finest | FEM (s): grid / finest |"
    )
    print("|---|---|---|---|---|---|")  # fmt: skip
    for k in range(a.draws):
        p = scene.sample_params(rng, "test", preset)
        drop = tuple(
            np.random.default_rng([a.seed, k]).uniform([-0.03, -0.03, 0.12], [0.03, 0.03, 0.28])
        )
        out = {}
        for g in a.grids:
            t0 = time.perf_counter()
            o = simulate_trampoline(
                *p, np.random.default_rng(0), n_grid=g, ball_subdivisions=subdivisions, drop=drop
            )
            sheet = o["mesh_pos"][:, : o["n_sheet"], 2]
            out[g] = (o["ball_centre"], float(sheet.min()), time.perf_counter() - t0)
        ref, ref_low, ref_s = out[a.grids[0]]
        descent = float(ref[0, 2] - ref[:, 2].min())
        for g in a.grids[1:]:
            c, low, s = out[g]
            gap = float(np.linalg.norm(c - ref, axis=1).max())
            print(
                f"| {p[4] * 1e3:.0f}, {p[5] * 1e3:.0f} | {p[0] / 1e6:.2f} | {g} | "
                f"{gap * 1e3:.1f} / {descent * 1e3:.1f} mm = {gap / descent:.0%} | "
                f"{low * 1e3:.1f} / {ref_low * 1e3:.1f} | {s:.2f} / {ref_s:.2f} |",
                flush=True,
            )


if __name__ == "__main__":
    main()
