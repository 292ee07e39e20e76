"""Encode time of the PEACH encoder with each FPS backend, alternating in one process.

The model is ``peach-bench``'s (a scene's ``small`` size, random weights, one generated
trajectory's shapes); each round encodes C = 1 and C = 8 contexts with every backend in turn,
so that a slow spell of a shared machine spreads over all of them.

    python benchmarks/fps_backends.py --scene deforming_block sheet_deformation trampoline
"""

from __future__ import annotations

import argparse
import json
import time

import numpy as np
import torch

from peach.cli.bench import _parser, build
from peach.speed import _batch


def main() -> None:
    p = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    p.add_argument("--scene", nargs="+", default=["deforming_block"])
    p.add_argument("--backends", nargs="+", default=["fpsample", "auto"])
    p.add_argument("--repeats", type=int, default=15)
    p.add_argument("--threads", type=int, default=1)
    args = p.parse_args()
    torch.set_num_threads(args.threads)
    out = {}
    for scene in args.scene:
        bench = _parser().parse_args(
            ["--scene", scene, "--size", "small", "--fem-trajectories", "1"]
        )
        module, w, _, _ = build(bench)
        module.eval()
        batches = {c: _batch(w, c, 1, False, False) for c in (1, 8)}
        times = {(b, c): [] for b in args.backends for c in batches}
        with torch.no_grad():
            for r in range(args.repeats + 1):  # round 0 warms up
                for b in args.backends:
                    module.encoder.fps_backend = b
                    for c, batch in batches.items():
                        t0 = time.perf_counter()
                        module.encode(batch)
                        if r:
                            times[(b, c)].append(time.perf_counter() - t0)
        out[scene] = {
            f"{b}, C = {c}": round(float(np.median(v)) * 1e3, 2) for (b, c), v in times.items()
        }
        print(scene, json.dumps(out[scene]), flush=True)


if __name__ == "__main__":
    main()
