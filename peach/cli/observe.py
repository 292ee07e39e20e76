"""``peach-observe recording=<file|folder> out=<context.npz> [ball_diameter=0.04]
[n_points=1024] [voxel=0.005] [extrinsics=board|given] [progress=true]``

Turns an RGB-D recording (an ``.npz``, or a folder with ``camera.yaml``, ``depth/*.png`` and
``rgb/*.png``; docs/real_world.md) into a context file that ``peach-simulate context=``
reads: the paper's real-world preprocessing, one cloud of ``n_points`` per frame.

- ``ball_diameter`` (metres): the ball's known size (else the recording's); ``none`` skips
  the ball (every point is the object's).
- ``extrinsics``: ``board`` estimates the camera pose from the ArUco board (needs
  ``peach[real]``); ``given`` uses the recording's ``extrinsics``; the default takes the
  recording's when it has them.
"""

from __future__ import annotations

import sys
from pathlib import Path

import numpy as np

from peach.cli._options import check_bool, parse_options, run_main
from peach.errors import ConfigError

PROG = "peach-observe"
OPTIONS = {
    "recording": None,
    "out": None,
    "ball_diameter": None,
    "n_points": "1024",
    "voxel": "0.005",
    "extrinsics": "auto",
    "progress": "true",
}
REQUIRED = ("recording", "out")


def parse_args(argv: list[str]) -> dict[str, str | None]:
    opts = parse_options(argv, OPTIONS, REQUIRED, __doc__)
    if not opts["out"].endswith(".npz"):
        raise ConfigError(f"out={opts['out']}: expected a .npz file name")
    if not opts["n_points"].isdigit() or int(opts["n_points"]) < 1:
        raise ConfigError(f"n_points={opts['n_points']}: expected a positive integer")
    for k in ("voxel",) + (() if opts["ball_diameter"] in (None, "none") else ("ball_diameter",)):
        try:
            ok = float(opts[k]) > 0
        except ValueError:
            ok = False
        if not ok:
            raise ConfigError(f"{k}={opts[k]}: expected a positive length in metres")
    if opts["extrinsics"] not in ("auto", "board", "given"):
        raise ConfigError(f"extrinsics={opts['extrinsics']}: expected auto, board or given")
    check_bool(opts, "progress")
    return opts


def run(opts: dict) -> dict:
    from dataclasses import replace

    from peach.depth.pipeline import PipelineConfig, process_recording
    from peach.depth.recording import read_recording
    from peach.io import atomic_write

    rec = read_recording(opts["recording"])
    if opts["extrinsics"] == "board":
        rec = replace(rec, extrinsics=None)
    elif opts["extrinsics"] == "given" and rec.extrinsics is None:
        raise ConfigError(f"extrinsics=given: {rec.source} has no extrinsics field")
    ball = opts["ball_diameter"]
    if ball is None and rec.ball_diameter is None:
        raise ConfigError(
            f"{rec.source} gives no ball_diameter: pass ball_diameter=<metres>, or "
            "ball_diameter=none for a scene without a ball"
        )
    diameter = rec.ball_diameter if ball is None else None if ball == "none" else float(ball)
    n = int(opts["n_points"])
    cfg = PipelineConfig(voxel=float(opts["voxel"]), n_points=n, n_intermediate=max(2 * n, 2048))
    cfg = replace(cfg, ball_diameter=diameter)
    context, info = process_recording(rec, cfg, progress=opts["progress"] == "true")
    out = Path(opts["out"])
    out.parent.mkdir(parents=True, exist_ok=True)
    atomic_write(out, lambda tmp: np.savez_compressed(tmp, **context))
    balls = [f["ball_centre"] for f in info["frames"]]
    return {
        "out": str(out),
        "frames": len(rec),
        "points": n,
        "calibration": info["calibration"],
        "frames_with_ball": sum(b is not None for b in balls),
        "ball_points_mean": float((context["pc_type"] == 1).sum(1).mean()),
    }


def main(argv: list[str] | None = None) -> int:
    return run_main(PROG, lambda: run(parse_args(sys.argv[1:] if argv is None else argv)))


if __name__ == "__main__":
    sys.exit(main())
