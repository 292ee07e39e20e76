"""``peach-demo``, the main job of ``make demo``: small Deforming Block data, PEACH (aux=both)
and No Context trained on the CPU, then test rollout MSE at C = 1 and the largest tested C and
their ratio.

    peach-demo [data_dir=data] [jobs=2] [runs_dir=runs/demo] [long=false]
               [preset=small] [peach-train overrides]

Standard (``make demo``): both runs train the small size's 10,000 steps side by side, one
process and one thread each (two single-threaded processes use two cores best), validated
and tested on a 0.998 weight average: ~40 minutes once the data exist, ~48 with generating
them. Measured on a 2-core CPU, seed 0: PEACH 1.97e-4 at C = 8, No Context 1.058e-3, 5.38x
(docs/results/deforming_block_demo.md).

``long=true`` (``make demo-long``): PEACH trains 20,000 steps and No Context its 10,000 (by
then it sits at the floor of any context-free model), one after the other with two threads
each, so the long PEACH run keeps both cores once No Context is done (not timed).

A status line reports progress every minute. Finished runs (with a ``metrics.json``) are not
trained again, so the command is idempotent; a finished run whose saved ``config.yaml``
differs from what the demo would train (e.g. one made with other defaults) is
refused, naming the settings. Overrides given here win over the demo's own.
"""

from __future__ import annotations

import csv
import json
import subprocess
import sys
import time
from dataclasses import dataclass
from pathlib import Path

from peach.errors import ConfigError

# The demo measures accuracy on clean simulated clouds; the sensor-artifact augmentation
# (on by default, meant for real depth data) is off so the recorded result stays comparable.
RUNS = (
    ("peach", ["method=peach", "aux=both", "augment=none"]),
    ("no_context", ["method=no_context", "augment=none"]),
)
# long=true: only PEACH gets more steps; No Context is at its floor well before its 10,000
LONG = {
    "peach": ["experiment_name=demo_long", "trainer.max_steps=20000", "trainer.val_every=1000"],
    "no_context": ["experiment_name=demo_long"],
}
OWN = {"data_dir": "data", "jobs": "2", "runs_dir": None, "long": "false", "preset": "small"}


@dataclass(frozen=True)
class Run:
    name: str
    cmd: list[str]
    run_dir: Path


def _bin(name: str) -> str:
    return str(Path(sys.executable).with_name(name))


def _key(override: str) -> str:
    return override.split("=", 1)[0].lstrip("+~")


def _merge(defaults: list[str], extra: list[str]) -> list[str]:
    """``defaults`` without the keys ``extra`` sets, then ``extra`` (Hydra refuses a key twice)."""
    given = {_key(a) for a in extra}
    return [a for a in defaults if _key(a) not in given] + extra


def parse_args(argv: list[str]) -> tuple[dict[str, str], list[str]]:
    """The demo's own ``key=value`` options (with defaults) and the peach-train overrides."""
    own = dict(OWN)
    extra = []
    for a in argv:
        if "=" not in a:
            raise ConfigError(f"expected key=value, got {a!r}")
        k, v = a.split("=", 1)
        if k in OWN:
            own[k] = v
        else:
            extra.append(a)
    own["long"] = own["long"].lower()
    if own["long"] not in ("true", "false"):
        raise ConfigError(f"long must be true or false, got {own['long']!r}")
    if own["runs_dir"] is None:
        own["runs_dir"] = "runs/demo_long" if own["long"] == "true" else "runs/demo"
    return own, extra


def plan(own: dict[str, str], extra: list[str]) -> tuple[list[Run], bool]:
    """The two peach-train runs and whether they train side by side (else one after another)."""
    long = own["long"] == "true"
    threads = 2 if long else 1
    runs = []
    for name, overrides in RUNS:
        run_dir = Path(own["runs_dir"]) / f"deforming_block_{name}"
        defaults = [
            "scene=deforming_block",
            f"preset={own['preset']}",
            "experiment=demo",
            f"data_dir={own['data_dir']}",
            *overrides,
            *(LONG[name] if long else []),
            f"num_threads={threads}",
            "trainer.progress=false",
        ]
        cmd = [_bin("peach-train"), *_merge(defaults, extra), f"hydra.run.dir={run_dir}"]
        runs.append(Run(name, cmd, run_dir))
    return runs, not long


def config_mismatch(run: Run, limit: int = 5) -> list[str]:
    """Settings where ``run``'s saved ``config.yaml`` differs from the config it would get now.

    Compares resolved configs key by key (Hydra's own settings are not part of them), so a
    run left from an older default, e.g. fewer steps, is not reported as the current demo.
    """
    from hydra import compose, initialize_config_dir
    from omegaconf import OmegaConf

    from peach.paths import conf_dir
    from peach.training.identity import config_differences, saved_config

    overrides = [a for a in run.cmd[1:] if not _key(a).startswith("hydra.")]
    with initialize_config_dir(str(conf_dir()), version_base="1.3"):
        planned = OmegaConf.to_container(compose("train", overrides=overrides), resolve=True)
    saved = saved_config(run.run_dir)
    if saved is None:
        return [f"{run.run_dir / 'config.yaml'} is missing"]
    return config_differences(saved, planned, limit)


def _progress(run_dir: Path) -> str:
    path = run_dir / "csv" / "metrics.csv"
    if not path.exists():
        return "starting"
    rows = list(csv.DictReader(path.open()))
    step = max((int(r["step"]) for r in rows), default=0)
    vals = [float(r["val/rollout_mse"]) for r in rows if r.get("val/rollout_mse")]
    return f"step {step}" + (f", val MSE {vals[-1]:.2e}" if vals else "")


def _train(runs: list[Run]) -> list[str]:
    """Start ``runs`` together and wait for them; the names of those that failed."""
    procs, logs = [], []
    for run in runs:
        run.run_dir.mkdir(parents=True, exist_ok=True)
        logs.append((run.run_dir / "stdout.log").open("w"))
        print("training:", " ".join(run.cmd[1:]), flush=True)
        procs.append((run, subprocess.Popen(run.cmd, stdout=logs[-1], stderr=subprocess.STDOUT)))
    t0 = next_report = time.time()
    while any(p.poll() is None for _, p in procs):
        time.sleep(5)
        if time.time() >= next_report + 60:
            next_report += 60
            status = " | ".join(f"{r.name}: {_progress(r.run_dir)}" for r, _ in procs)
            print(f"[{(time.time() - t0) / 60:5.1f} min] {status}", flush=True)
    for log in logs:
        log.close()
    failed = [r for r, p in procs if p.returncode != 0]
    for r in failed:
        print(f"{r.name} failed; see {r.run_dir / 'stdout.log'}", file=sys.stderr)
    return [r.name for r in failed]


def report(results: dict[str, dict]) -> str:
    """The demo's table: test MSE at C = 1 and the largest tested C, and the two ratios."""
    p, n = results["peach"]["test"]["rollout_mse"], results["no_context"]["test"]["rollout_mse"]
    big = str(max(int(c) for c in p))
    lines = [
        "Deforming Block: test full-rollout MSE (normalised coordinates)",
        f"{'method':<12}{'C=1':>12}{'C=' + big:>12}{'steps':>8}{'train s':>10}",
    ]
    for name, r in results.items():
        m = r["test"]["rollout_mse"]
        lines.append(
            f"{name:<12}{m['1']:>12.3e}{m[big]:>12.3e}{r['train']['steps']:>8}"
            f"{r['train']['wall_s']:>10.0f}"
        )
    lines.append(f"No Context / PEACH at C={big}: {n[big] / p[big]:.2f}x   (paper: 35x)")
    lines.append(
        f"PEACH MSE at C=1 / C={big}: {p['1'] / p[big]:.2f}   (>= 1: more context does not hurt)"
    )
    return "\n".join(lines)


def main(argv: list[str] | None = None) -> int:
    try:
        own, extra = parse_args(sys.argv[1:] if argv is None else argv)
    except ConfigError as exc:
        print(f"peach-demo: error: {exc}", file=sys.stderr)
        return 2
    data = subprocess.run(
        [
            _bin("peach-data"),
            "scene=deforming_block",
            f"preset={own['preset']}",
            f"data_dir={own['data_dir']}",
            f"jobs={own['jobs']}",
        ]
    )
    if data.returncode:  # peach-data has printed why
        return data.returncode
    runs, together = plan(own, extra)
    todo = []
    for run in runs:
        if not (run.run_dir / "metrics.json").exists():
            todo.append(run)
            continue
        stale = config_mismatch(run)
        if stale:
            print(
                f"peach-demo: {run.run_dir} holds a finished {run.name} run of another "
                f"configuration ({'; '.join(stale)}); remove it or pass another runs_dir=",
                file=sys.stderr,
            )
            return 2
        print(f"{run.run_dir}/metrics.json exists: not training {run.name} again")
    batches = [todo] if together else [[r] for r in todo]
    for batch in batches:
        if batch and _train(batch):
            return 1
    results = {r.name: json.loads((r.run_dir / "metrics.json").read_text()) for r in runs}
    print("\n" + report(results))
    return 0


if __name__ == "__main__":
    sys.exit(main())
