"""The main job of ``make demo``: small Deforming Block data, PEACH (aux=both) and No Context
trained on the CPU, then test rollout MSE at C = 1 and 8 and the No-Context/PEACH ratio.

    python -m peach.demo [data_dir=data] [jobs=2] [runs_dir=runs/demo] [peach-train overrides]

The two runs train side by side, one process and one thread each (two single-threaded
processes used both cores best here); a status line reports their progress. Finished runs
(with a ``metrics.json``) are not trained again, so the command is idempotent.
"""

from __future__ import annotations

import csv
import json
import subprocess
import sys
import time
from pathlib import Path

# The demo measures accuracy on clean simulated clouds; the sensor-artifact augmentation
# (on by default, meant for real depth data) is off so the recorded result stays comparable.
RUNS = (
    ("peach", ["method=peach", "aux=both", "augment=none"]),
    ("no_context", ["method=no_context", "augment=none"]),
)
OWN = ("data_dir", "jobs", "runs_dir")


def _bin(name: str) -> str:
    return str(Path(sys.executable).with_name(name))


def _progress(run_dir: Path) -> str:
    path = run_dir / "csv" / "metrics.csv"
    if not path.exists():
        return "starting"
    rows = list(csv.DictReader(path.open()))
    step = max((int(r["step"]) for r in rows), default=0)
    vals = [float(r["val/rollout_mse"]) for r in rows if r.get("val/rollout_mse")]
    return f"step {step}" + (f", val MSE {vals[-1]:.2e}" if vals else "")


def main(argv: list[str] | None = None) -> int:
    argv = sys.argv[1:] if argv is None else argv
    args = dict(a.split("=", 1) for a in argv if a.split("=", 1)[0] in OWN)
    extra = [a for a in argv if a.split("=", 1)[0] not in OWN]
    data_dir, jobs = args.get("data_dir", "data"), args.get("jobs", "2")
    runs_dir = Path(args.get("runs_dir", "runs/demo"))
    subprocess.run(
        [
            _bin("peach-data"),
            "scene=deforming_block",
            "preset=small",
            f"data_dir={data_dir}",
            f"jobs={jobs}",
        ],
        check=True,
    )
    procs: dict[str, tuple[subprocess.Popen, Path]] = {}
    for name, overrides in RUNS:
        run_dir = runs_dir / f"deforming_block_{name}"
        if (run_dir / "metrics.json").exists():
            print(f"{run_dir}/metrics.json exists: not training {name} again")
            continue
        run_dir.mkdir(parents=True, exist_ok=True)
        out = (run_dir / "stdout.log").open("w")
        cmd = [
            _bin("peach-train"),
            "scene=deforming_block",
            "preset=small",
            "experiment=demo",
            f"data_dir={data_dir}",
            *overrides,
            "num_threads=1",
            "trainer.progress=false",
            *extra,
            f"hydra.run.dir={run_dir}",
        ]
        print("training:", " ".join(cmd[1:]))
        procs[name] = (subprocess.Popen(cmd, stdout=out, stderr=subprocess.STDOUT), run_dir)
    t0 = time.time()
    while any(p.poll() is None for p, _ in procs.values()):
        time.sleep(5)
        if int(time.time() - t0) % 60 < 5:
            status = " | ".join(f"{n}: {_progress(d)}" for n, (_, d) in procs.items())
            print(f"[{(time.time() - t0) / 60:5.1f} min] {status}", flush=True)
    failed = [n for n, (p, d) in procs.items() if p.returncode != 0]
    if failed:
        for n in failed:
            print(f"{n} failed; see {procs[n][1] / 'stdout.log'}", file=sys.stderr)
        return 1
    results = {
        n: json.loads((runs_dir / f"deforming_block_{n}" / "metrics.json").read_text())
        for n, _ in RUNS
    }
    p, n = results["peach"]["test"]["rollout_mse"], results["no_context"]["test"]["rollout_mse"]
    print("\nDeforming Block, small preset: test full-rollout MSE (normalised coordinates)")
    print(f"{'method':<12}{'C=1':>12}{'C=8':>12}{'steps':>8}{'train s':>10}")
    for name, r in results.items():
        m = r["test"]["rollout_mse"]
        print(
            f"{name:<12}{m['1']:>12.3e}{m['8']:>12.3e}{r['train']['steps']:>8}"
            f"{r['train']['wall_s']:>10.0f}"
        )
    print(f"No Context / PEACH at C=8: {n['8'] / p['8']:.2f}x   (paper: 35x; bar here: > 5x)")
    print(
        f"PEACH MSE at C=1 / C=8: {p['1'] / p['8']:.2f}   (bar: >= 1, more context must not hurt)"
    )
    return 0


if __name__ == "__main__":
    sys.exit(main())
