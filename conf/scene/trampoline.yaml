# Trampoline (3D): pre-stretched clamped rubber membrane, dropped rigid ball (node_type 3);
# E, thickness, Prony g and tau, ball diameter and mass vary per task.
name: trampoline
dim: 3
mgn_noise: 5.0e-4     # MeshGraphNets training noise (normalised coordinates; paper: 5e-4)
collider_radius: 1.0  # ball-sheet graph edges: in-plane footprint + this many median edge lengths


# Sizes that differ from the preset's table (conf/preset/<preset>.yaml). The small data's
# graph has 407 nodes (13 x 13 sheet + 42-node ball; ~4x the block) and trains with one task
# per batch. The schedule is the Deforming Block's recipe with 5-frame time patches (the
# 25-frame drop in 5 latent frames), chosen by Oracle / No Context probes
# (docs/results/benchmark.md, Trampoline).
sizes:
  small:
    batch_size: 1
    max_val_targets: 1
    points_per_frame: 256
    simulator_time_patch: 5
    max_steps: 6000
    val_every: 500
    lr: 2.0e-3
    ema_decay: 0.998
