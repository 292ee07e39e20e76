"""Test-time-optimisation results (``benchmarks/test_time_optimisation.py --json``) as
points of the speed-against-accuracy chart: the time to fit the material of one task plus one
rollout, against the rollout MSE of the fitted latent."""

from __future__ import annotations

import json
from dataclasses import dataclass
from pathlib import Path

from peach.report.json_inputs import json_files, non_negative


@dataclass(frozen=True)
class TTOPoint:
    path: Path
    scene: str
    method: str  # the method whose simulator was optimised through
    mse: float
    inference_ms: float  # fit per task + one rollout
    iters: int
    init: str

    @property
    def label(self) -> str:
        return f"TTO ({self.iters} steps)"


def read_tto(path: Path) -> TTOPoint:
    """One benchmark file; ValueError naming the file and field when malformed."""
    try:
        d = json.loads(path.read_text())
    except (OSError, json.JSONDecodeError) as exc:
        raise ValueError(f"{path}: not readable JSON ({exc})") from None
    tto, enc = d.get("tto"), d.get("encoder") or {}
    if not isinstance(tto, dict):
        raise ValueError(f"{path}: no 'tto' block (not a test_time_optimisation.py file)")
    mse, fit = non_negative(tto.get("rollout_mse")), non_negative(tto.get("fit_seconds_per_task"))
    for name, v in (("tto.rollout_mse", mse), ("tto.fit_seconds_per_task", fit)):
        if v is None:
            raise ValueError(f"{path}: {name} must be a non-negative number")
    if not isinstance(d.get("scene"), str):
        raise ValueError(f"{path}: scene must be a string")
    rollout = non_negative(enc.get("rollout_seconds_per_target")) or 0.0
    return TTOPoint(
        path=path,
        scene=d["scene"],
        method=str(d.get("method") or "oracle"),
        mse=mse,
        inference_ms=(fit + rollout) * 1e3,
        iters=int(tto.get("iters", 0)),
        init=str(tto.get("init", "zeros")),
    )


def load_tto(paths, warnings: list[str]) -> list[TTOPoint]:
    """Every readable file under ``paths``; unreadable ones become warnings."""
    points = []
    for f in json_files(paths, "--tto"):
        try:
            points.append(read_tto(f))
        except ValueError as exc:
            warnings.append(f"--tto: {exc}")
    return points
