# Trampoline (3D): pre-stretched clamped rubber membrane, dropped rigid ball (node_type 3);
# E, thickness, Prony g and tau, ball diameter and mass vary per task.
name: trampoline
dim: 3
mgn_noise: 5.0e-4     # MeshGraphNets training noise (normalised coordinates; paper: 5e-4)
collider_radius: 1.0  # ball-sheet graph edges: in-plane footprint + this many median edge lengths

# Model sizes per preset, set by hand (this scene has no sizing sweep): the Deforming
# Block's widths; ~1,360 nodes per graph (16x the block), so the small preset trains with one
# task per batch (ms per step in docs/scenes/trampoline.md).
sizes:
  tiny:
    latent_dim: 16
    encoder_width: 16
    tokenizer_widths: [16, 16, 32]
    frame_stride: 1
    points_per_frame: 32
    simulator_width: 16
    simulator_blocks: 1
    batch_size: 2
    max_steps: 4
    val_every: 2
    max_val_targets: 1
    max_test_targets: 1
    sdf_queries: 16
    context_max: 2
    test_context_sizes: [1, 2]
  small:
    latent_dim: 64
    encoder_width: 64
    tokenizer_widths: [32, 64, 128]
    frame_stride: 2
    points_per_frame: 256
    simulator_width: 48
    simulator_blocks: 8
    batch_size: 1
    max_steps: 2000
    val_every: 200
    max_val_targets: 1
    max_test_targets: null
    sdf_queries: 128
    context_max: 8
    test_context_sizes: [1, 2, 3, 4, 5, 6, 7, 8]
  paper:
    latent_dim: 128
    encoder_width: 128
    tokenizer_widths: [128, 256, 512]
    frame_stride: 1
    points_per_frame: null
    simulator_width: 128
    simulator_blocks: 15
    batch_size: 1
    max_steps: 500000
    val_every: 5000
    max_val_targets: null
    max_test_targets: null
    sdf_queries: 256
    context_max: 8
    test_context_sizes: [1, 2, 3, 4, 5, 6, 7, 8]
