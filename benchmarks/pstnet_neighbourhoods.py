"""How full PSTNet's balls are on a scene's training clouds, for a fixed and a scaled radius.

For clouds as the PSTNet encoder sees them (every ``frame_stride``-th observed frame, FPS to
``points_per_frame`` points), with the layer layout of ``peach_plugins.encoders.pstnet``:

* layer 1 (radius r, one frame): FPS anchors of half the points, neighbours in their frame;
* layer 2 (radius 2r, frames t-1..t+1): anchors of a quarter of the points, neighbours among
  the layer-1 anchors of the adjacent frames (the temporal window).

It prints the median number of points within the ball, the fraction of balls holding at least
two points (one is the anchor itself in layer 1), and the fraction of layer-2 windows whose
adjacent frame has no point within 2r (PSTNet then falls back to index 0).

    python benchmarks/pstnet_neighbourhoods.py --data-dir data --scene deforming_block \
        --frame-stride 4 --points-per-frame 64 --radius 0.1 auto
"""

from __future__ import annotations

import argparse

import torch
from encoder_clouds import add_cloud_args, encoder_cloud, open_train_split

from peach.interfaces import ModelSpec
from peach_plugins.encoders.peach_encoder.patches import batched_gather
from peach_plugins.encoders.pstnet import PstnetEncoder
from peach_plugins.encoders.pstnet.pst_conv import fps


def _counts(anchors: torch.Tensor, points: torch.Tensor, radius: float) -> torch.Tensor:
    """Points of ``points [G, N, D]`` within ``radius`` of each anchor ``[G, M, D]`` -> [G, M]."""
    return (torch.cdist(anchors, points) < radius).sum(-1)


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    add_cloud_args(ap)
    ap.add_argument("--radius", nargs="+", default=["0.1", "auto"])
    ap.add_argument("--radius-per-spacing", type=float, default=2.0)
    ap.add_argument("--trajectories", type=int, default=32)
    a = ap.parse_args()
    _, store, stats = open_train_split(a)
    clouds = []
    for i in range(a.trajectories):
        rec = store.traj(i % store.n_tasks, (i // store.n_tasks) % store.n_traj(0))
        clouds.append(encoder_cloud(rec["pc_pos"], stats, a.frame_stride, a.points_per_frame)[0])
    x = torch.stack(clouds)  # [G, K', P', D]
    g, k, _, d = x.shape
    p = rec["pc_pos"].shape[1]  # stored points per frame
    spec = ModelSpec(
        dim=d,
        n_params=1,
        n_frames=2,
        n_observed=k * a.frame_stride,
        n_points=p,
        latent_dim=8,
        point_spacing=stats.point_spacing,
    )
    spacing = PstnetEncoder.encoder_spacing(spec, a.points_per_frame)
    print(
        f"{a.scene}: {g} trajectories, {k} frames of {a.points_per_frame} points; median "
        f"nearest-neighbour spacing {spacing:.4f} at that size ({stats.point_spacing:.4f} at "
        f"the stored {p})"
    )
    f1 = x.reshape(g * k, a.points_per_frame, d)
    a1 = batched_gather(f1, fps(f1, a.points_per_frame // 2))
    a1 = a1.reshape(g, k, -1, d)  # layer-1 anchors = layer-2 points
    f2 = a1.reshape(g * k, -1, d)
    a2 = batched_gather(f2, fps(f2, f2.shape[1] // 2)).reshape(g, k, -1, d)
    for r in a.radius:
        radius = a.radius_per_spacing * spacing if r == "auto" else float(r)
        n1 = _counts(a1.reshape(g * k, -1, d), f1, radius)
        n2 = _counts(
            a2[:, 1:].reshape(g * (k - 1), -1, d),
            a1[:, :-1].reshape(g * (k - 1), -1, d),
            2 * radius,
        )
        print(
            f"  r = {radius:.4f} ({r}): layer 1 median {n1.double().median():.0f} points per "
            f"ball, {(n1 >= 2).double().mean():.0%} with >= 2; layer 2 windows with an empty "
            f"previous frame {(n2 == 0).double().mean():.0%}, median {n2.double().median():.0f}"
        )


if __name__ == "__main__":
    main()
