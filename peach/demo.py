"""The main job of ``make demo``: small Deforming Block data, PEACH (aux=both) and No Context
trained on the CPU, then test rollout MSE at C = 1 and 8 and the No-Context/PEACH ratio.

    python -m peach.demo [data_dir=data] [jobs=2] [runs_dir=runs/demo] [extra peach-train overrides]

Finished runs (with a ``metrics.json``) are not trained again, so the command is idempotent.
"""

from __future__ import annotations

import json
import subprocess
import sys
from pathlib import Path

RUNS = (("peach", ["method=peach", "aux=both"]), ("no_context", ["method=no_context"]))


def _bin(name: str) -> str:
    return str(Path(sys.executable).with_name(name))


def main(argv: list[str] | None = None) -> int:
    args = dict(a.split("=", 1) for a in (argv if argv is not None else sys.argv[1:])
                if a.split("=", 1)[0] in ("data_dir", "jobs", "runs_dir"))
    extra = [a for a in (argv if argv is not None else sys.argv[1:])
             if a.split("=", 1)[0] not in ("data_dir", "jobs", "runs_dir")]
    data_dir, jobs = args.get("data_dir", "data"), args.get("jobs", "2")
    runs_dir = Path(args.get("runs_dir", "runs/demo"))
    subprocess.run([_bin("peach-data"), "scene=deforming_block", "preset=small",
                    f"data_dir={data_dir}", f"jobs={jobs}"], check=True)
    results = {}
    for name, overrides in RUNS:
        run_dir = runs_dir / f"deforming_block_{name}"
        if not (run_dir / "metrics.json").exists():
            subprocess.run([_bin("peach-train"), "scene=deforming_block", "preset=small",
                            "experiment=demo", f"data_dir={data_dir}", *overrides, *extra,
                            f"hydra.run.dir={run_dir}"], check=True)
        else:
            print(f"{run_dir}/metrics.json exists: not training {name} again")
        results[name] = json.loads((run_dir / "metrics.json").read_text())
    p, n = results["peach"]["test"]["rollout_mse"], results["no_context"]["test"]["rollout_mse"]
    print("\nDeforming Block, small preset: test full-rollout MSE (normalised coordinates)")
    print(f"{'method':<12}{'C=1':>12}{'C=8':>12}{'train s':>10}")
    for name, r in results.items():
        m = r["test"]["rollout_mse"]
        print(f"{name:<12}{m['1']:>12.3e}{m['8']:>12.3e}{r['train']['wall_s']:>10.0f}")
    print(f"No Context / PEACH at C=8: {n['8'] / p['8']:.1f}x   (paper: 35x; bar here: > 5x)")
    print(f"PEACH C=1 / C=8: {p['1'] / p['8']:.2f}   (bar: >= 1, more context must not hurt)")
    return 0


if __name__ == "__main__":
    sys.exit(main())
