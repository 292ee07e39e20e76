"""How far a message-passing simulator must see on the Bending Beam, per element size.

    python benchmarks/beam_mesh_reach.py [--draws 12] [--scales 1 2 2.5 3] [--hops 8 10 15]

The beam's only time-varying input is the end load, known on the right edge's nodes, and its
vertical component is drawn symmetric about zero. A simulator of B message-passing blocks
passes information B mesh hops, so a node more than B hops from the loaded edge sees nothing
that depends on the load's sign: its best prediction is the mean over loads, zero
displacement, whatever the simulator knows of the material. The squared displacement of
those nodes is a floor under the full-rollout MSE of the Oracle and No Context alike.

Each draw takes a material and one trajectory's geometry and load from the scene's own
distributions and simulates it at every element size (``mesh_scale`` times the drawn size;
the scene's ``mesh_scale`` option). Per size it prints the node count, the most hops from the
loaded edge, the FEM time, the tip's largest deviation from the finest size (a fraction of
the finest tip path's largest displacement), and, per reach, the floor as a fraction of the
MSE of staying at the initial state (means over draws).
"""

from __future__ import annotations

import argparse
import time
from collections import deque

import numpy as np

from peach.data.format import PREDICTED_NODE_TYPES
from peach.data.graph import mesh_edges
from peach_plugins.scenes.bending_beam import BendingBeam
from peach_plugins.scenes.bending_beam.physics import sample_trajectory_inputs, simulate_beam


def hops_from(sources: np.ndarray, edges: np.ndarray, n: int) -> np.ndarray:
    """Graph distance ``[n]`` of every node to the nearest source (``edges [2, E]``)."""
    nbrs: list[list[int]] = [[] for _ in range(n)]
    for s, r in edges.T:
        nbrs[s].append(r)
    hop = np.full(n, np.iinfo(np.int64).max)
    hop[sources] = 0
    queue = deque(int(s) for s in sources)
    while queue:
        a = queue.popleft()
        for b in nbrs[a]:
            if hop[b] > hop[a] + 1:
                hop[b] = hop[a] + 1
                queue.append(b)
    return hop


def measure(sim: dict, hops: list[int]) -> dict:
    """Floors (mean squared displacement of out-of-reach nodes) and staying still, per node
    and frame, world units."""
    pos, typ, load = sim["mesh_pos"], sim["node_type"], sim["node_load"]
    n = pos.shape[1]
    loaded = np.flatnonzero(np.abs(load).max(axis=(0, 2)) > 0)
    hop = hops_from(loaded, mesh_edges(sim["cells"]), n)
    keep = np.isin(typ, PREDICTED_NODE_TYPES)
    d2 = ((pos - pos[0]) ** 2).sum(-1)[1:, keep]  # [T-1, N']
    return {
        "nodes": n,
        "max_hops": int(hop.max()),
        "still": float(d2.mean()),
        "floor": {h: float((d2 * (hop[keep] > h)).mean()) for h in hops},
    }


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--draws", type=int, default=12)
    ap.add_argument("--scales", type=float, nargs="+", default=[1.0, 2.0, 2.5, 3.0])
    ap.add_argument("--hops", type=int, nargs="+", default=[8, 10, 15])
    ap.add_argument("--seed", type=int, default=5)
    a = ap.parse_args()
    if any(s <= 0 for s in a.scales) or any(h < 0 for h in a.hops) or a.draws < 1:
        ap.error("--scales must be > 0, --hops >= 0 and --draws >= 1")
    scene = BendingBeam()
    preset = scene.preset("small")
    rng = np.random.default_rng(a.seed)
    rows: dict[float, list[dict]] = {s: [] for s in a.scales}
    for k in range(a.draws):
        young, poisson, tau = scene.sample_params(rng, "test", preset)
        inputs = sample_trajectory_inputs(rng)
        ref_tip = None
        for s in a.scales:
            t0 = time.perf_counter()
            sim = simulate_beam(
                young, poisson, tau, **(inputs | {"mesh_size": inputs["mesh_size"] * s})
            )
            row = measure(sim, a.hops) | {"fem_s": time.perf_counter() - t0}
            if ref_tip is None:
                ref_tip = sim["tip"]
            peak = float(np.linalg.norm(ref_tip, axis=1).max())
            row["tip_gap"] = float(np.linalg.norm(sim["tip"] - ref_tip, axis=1).max()) / peak
            rows[s].append(row)
        print(f"draw {k + 1}/{a.draws}: E {young:.2f}, length {inputs['length']:.2f}", flush=True)

    head = " | ".join(f"floor at {h} hops / still" for h in a.hops)
    print(
        f"\n| mesh_scale | nodes | most hops from the load | FEM (s) | tip gap to scale {a.scales[0]:g} | {head} |"
    )
    print("|---" * (5 + len(a.hops)) + "|")
    for s, rs in rows.items():
        still = np.mean([r["still"] for r in rs])
        floors = " | ".join(f"{np.mean([r['floor'][h] for r in rs]) / still:.2f}" for h in a.hops)
        print(
            f"| {s:g} | {np.median([r['nodes'] for r in rs]):.0f} | "
            f"{np.median([r['max_hops'] for r in rs]):.0f} | {np.median([r['fem_s'] for r in rs]):.2f} | "
            f"{np.max([r['tip_gap'] for r in rs]):.1%} | {floors} |"
        )


if __name__ == "__main__":
    main()
