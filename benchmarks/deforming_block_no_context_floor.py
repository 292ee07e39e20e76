"""The error floor of any simulator without context on the Deforming Block.

For a few initial conditions, simulate each with Poisson ratios spread over the task range
and report the variance of the trajectories about their mean (normalised coordinates, free
nodes, frames 1..T-1): the lowest full-rollout MSE a context-free predictor can reach.

    python benchmarks/deforming_block_no_context_floor.py [--scale 0.3621] [--conditions 6]

``--scale`` is the position scale of the training split (``Stats.pos_scale``).
"""

import argparse

import numpy as np

from peach_plugins.scenes.deforming_block import NU_RANGE
from peach_plugins.scenes.deforming_block.physics import simulate_block


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--scale", type=float, default=0.3621)
    ap.add_argument("--conditions", type=int, default=6)
    ap.add_argument("--nus", type=int, default=8)
    a = ap.parse_args()
    nus = np.linspace(*NU_RANGE, a.nus)
    var = []
    for g in range(a.conditions):
        trajs = []
        for nu in nus:
            sim = simulate_block(float(nu), np.random.default_rng(100 + g))  # same geometry
            trajs.append(sim["mesh_pos"][:, sim["node_type"] == 0] / a.scale)
        x = np.stack(trajs)  # [nu, T, N, 2]
        var.append(float(((x - x.mean(0)) ** 2)[:, 1:].mean()))
        print(f"condition {g}: variance over nu {var[-1]:.3e}")
    print(f"No-Context floor (mean over conditions): {np.mean(var):.3e}")


if __name__ == "__main__":
    main()
