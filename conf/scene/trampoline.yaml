# Trampoline (3D): pre-stretched clamped rubber membrane, dropped rigid ball (node_type 3);
# E, thickness, Prony g and tau, ball diameter and mass vary per task.
name: trampoline
dim: 3
mgn_noise: 5.0e-4     # MeshGraphNets training noise (normalised coordinates; paper: 5e-4)
collider_radius: 1.0  # ball-sheet graph edges: in-plane footprint + this many median edge lengths


# Sizes that differ from the preset's table (conf/preset/<preset>.yaml), set by hand (no
# sizing sweep on this scene yet): ~1,360 nodes per graph (16x the block), so the small
# preset trains with one task per batch (ms per step in docs/scenes/trampoline.md).
sizes:
  small:
    batch_size: 1
    max_val_targets: 1
    points_per_frame: 256
