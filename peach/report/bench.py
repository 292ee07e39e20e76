"""Inference timings from ``peach-bench --json`` files, for the speed-against-accuracy chart.

Timings taken while training runs share the cores are mostly noise; a quiet ``peach-bench``
run of the same model is not. A bench file serves a group of runs when it names the same
scene and method and its model has the same parameter counts (encoder, simulator, aux): the
counts follow from every size setting, so equal counts mean the same architecture.
"""

from __future__ import annotations

import json
from dataclasses import dataclass
from pathlib import Path

from peach.report.json_inputs import json_files, non_negative


@dataclass(frozen=True)
class BenchTiming:
    path: Path
    scene: str
    method: str
    n_params: tuple[int, int, int]  # encoder, simulator, aux
    encode_ms: dict[int, float]  # context size -> ms
    rollout_ms: float  # one trajectory, batch 1
    threads: int
    fem_ms: float | None
    date: str
    compiled: bool = False  # rollouts timed through torch.compile (peach-bench --compile)
    device: str = "cpu"  # peach-bench --device

    @property
    def on_cpu(self) -> bool:
        return self.device.split(":")[0] == "cpu"

    @property
    def inference_ms(self) -> float:
        """Encoding the largest timed context plus one rollout (the runs' definition)."""
        encode = self.encode_ms[max(self.encode_ms)] if self.encode_ms else 0.0
        return encode + self.rollout_ms

    @property
    def label(self) -> str:
        comp = ", compiled" if self.compiled else ""
        if not self.on_cpu:
            return f"peach-bench, {self.device}{comp}"
        return f"peach-bench, {self.threads} thread{'s' if self.threads != 1 else ''}{comp}"


# A file with none of these keys is another benchmark's output kept beside the timings (a
# folder such as docs/results/speed holds both), not a broken peach-bench file.
BENCH_KEYS = ("scene", "encode_ms", "rollout_ms_per_trajectory")


class NotBenchFile(ValueError):
    """A JSON object without any of peach-bench's keys."""


def read_bench(path: Path) -> BenchTiming:
    """One ``peach-bench --json`` file; ValueError naming the file and field when malformed,
    NotBenchFile when the object has none of peach-bench's keys."""
    try:
        d = json.loads(path.read_text())
    except (OSError, json.JSONDecodeError) as exc:
        raise ValueError(f"{path}: not a readable JSON file ({exc})") from exc
    if not isinstance(d, dict):
        raise ValueError(f"{path}: expected a JSON object from peach-bench --json")
    if not any(k in d for k in BENCH_KEYS):
        raise NotBenchFile(str(path))
    for key in ("scene", "method"):
        if not isinstance(d.get(key), str):
            raise ValueError(f"{path}: field {key!r} must be a string")
    counts = d.get("n_params")
    if not isinstance(counts, dict) or not all(
        isinstance(counts.get(k), int) for k in ("encoder", "simulator", "aux")
    ):
        raise ValueError(f"{path}: field 'n_params' must hold integer encoder/simulator/aux")
    rollout = non_negative((d.get("rollout_ms_per_trajectory") or {}).get("1"))
    if rollout is None:
        raise ValueError(f"{path}: field 'rollout_ms_per_trajectory' needs a batch-1 time ('1')")
    encode = {}
    for c, ms in (d.get("encode_ms") or {}).items():
        if not str(c).isdigit() or non_negative(ms) is None:
            raise ValueError(f"{path}: field 'encode_ms' must map context sizes to ms")
        encode[int(c)] = float(ms)
    return BenchTiming(
        path=path,
        scene=d["scene"],
        method=d["method"],
        n_params=(counts["encoder"], counts["simulator"], counts["aux"]),
        encode_ms=encode,
        rollout_ms=rollout,
        threads=int(d.get("threads", 1)),
        fem_ms=non_negative(d.get("fem_ms_per_trajectory")),
        date=str(d.get("date", "")),
        compiled=d.get("rollout_compiled") is True,
        device=str(d.get("device", "cpu")),
    )


def load_bench(paths, warnings: list[str]) -> list[BenchTiming]:
    """Every bench file under ``paths``; malformed files are left out with a warning each,
    other benchmarks' JSON files with one warning naming them all."""
    out, others = [], []
    for f in json_files(paths, "--bench"):
        try:
            out.append(read_bench(f))
        except NotBenchFile:
            others.append(f.name)
        except ValueError as exc:
            warnings.append(f"bench file left out: {exc}")
    if others:
        keys = ", ".join(repr(k) for k in BENCH_KEYS)
        warnings.append(
            f"{len(others)} JSON file(s) under --bench are not peach-bench timings (none of "
            f"{keys}) and were not used: {', '.join(others)}"
        )
    return out


def match_bench(
    timings: list[BenchTiming], scene: str, method: str, n_params
) -> BenchTiming | None:
    """The timing of ``method`` on ``scene`` whose parameter counts equal ``n_params``
    (encoder, simulator, aux): on the CPU before another device and eager before compiled
    (the runs time eager rollouts on the CPU), then the latest file."""
    hits = [
        t
        for t in timings
        if t.scene == scene and t.method == method and t.n_params == tuple(n_params)
    ]
    return (
        max(hits, key=lambda t: (t.on_cpu, not t.compiled, t.date, str(t.path))) if hits else None
    )
