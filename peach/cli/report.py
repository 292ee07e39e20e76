"""``peach-report RUN_DIR [RUN_DIR ...] --out FOLDER [--fem-seconds scene=SECONDS ...]
[--bench FILE_OR_FOLDER ...] [--tto FILE_OR_FOLDER ...]``."""

from __future__ import annotations

import argparse
import os
import sys

from peach.errors import PeachError

PROG = "peach-report"


def _parser() -> argparse.ArgumentParser:
    p = argparse.ArgumentParser(
        prog=PROG,
        description=(
            "Tables (Markdown) and plots (PNG) from training runs: main results, context size, "
            "ablations, speed vs. accuracy, rollout stability (per step, test-time noise and "
            "dropout, divergence), latent space (PCA), qualitative meshes (predicted vs. ground "
            "truth); index.md links them all. Runs are grouped by scene, method, aux, "
            "augmentation, model size, training steps and any other differing config setting; "
            "seeds are the replicates (mean ± std)."
        ),
        epilog=(
            "Each RUN_DIR may be a run directory, a folder searched recursively for files named "
            "metrics.json or *metrics.json (a sweep, several sweeps), or such a file. "
            "Example: peach-report runs/ multirun/ --out report --fem-seconds deforming_block=0.31"
        ),
    )
    p.add_argument("paths", nargs="+", metavar="RUN_DIR", help="run directory or folder of runs")
    p.add_argument("--out", required=True, metavar="FOLDER", help="folder to write the report to")
    p.add_argument(
        "--fem-seconds",
        nargs="+",
        action="extend",
        default=[],
        metavar="SCENE=SECONDS",
        help="the scene's FEM generator time per trajectory, drawn as the 'FEM' line of "
        "speed_accuracy.png (repeatable)",
    )
    p.add_argument(
        "--bench",
        nargs="+",
        action="extend",
        default=[],
        metavar="FILE_OR_FOLDER",
        help="peach-bench --json files (or folders of them): the speed chart takes a group's "
        "inference time from the bench file of the same model (scene, method, parameter "
        "counts) instead of the times the runs measured",
    )
    p.add_argument(
        "--tto",
        nargs="+",
        action="extend",
        default=[],
        metavar="FILE_OR_FOLDER",
        help="benchmarks/test_time_optimisation.py --json files (or folders): test-time "
        "optimisation drawn beside the methods in the speed chart",
    )
    p.add_argument(
        "--ablation-method",
        default="peach",
        metavar="METHOD",
        help="method whose aux / augmentation variants ablations.* shows (default: peach)",
    )
    return p


def main(argv: list[str] | None = None) -> int:
    args = _parser().parse_args(argv)
    os.environ.setdefault("MPLBACKEND", "Agg")
    from peach.report import build_report, parse_fem_seconds

    try:
        report = build_report(
            args.paths,
            args.out,
            fem_seconds=parse_fem_seconds(args.fem_seconds),
            ablation_method=args.ablation_method,
            bench=args.bench,
            tto=args.tto,
        )
    except PeachError as exc:
        print(f"{PROG}: error: {exc}", file=sys.stderr)
        sys.exit(2)
    coll = report.collection
    print(
        f"{PROG}: read {len(coll.runs)} runs ({len(coll.skipped)} skipped) in {len(report.groups)} groups"
    )
    print(f"output folder: {report.out}")
    for f in report.files:
        print(f"  {f}")
    for sec in report.sections.values():
        if not sec.written:
            print(f"  (no {sec.name}: {sec.reason})")
    for s in coll.skipped:
        print(f"skipped {s.path}: {s.reason}", file=sys.stderr)
    return 0


if __name__ == "__main__":
    sys.exit(main())
