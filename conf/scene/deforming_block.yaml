# Deforming Block (2D): trapezoid block, rigid circular collider, Poisson ratio varies.
name: deforming_block
dim: 2
mgn_noise: 7.0e-4     # MeshGraphNets training noise (normalised coordinates; paper: 7e-4)
collider_radius: 1.0  # collider-object graph edges: within this many median edge lengths

# Model sizes per preset: no bigger than the scene needs. small = size s, the sizing rule's
# choice after 2,000 steps (docs/results/cpu_experiments.md, "Sizing").
sizes:
  tiny:
    latent_dim: 16
    encoder_width: 16
    tokenizer_widths: [16, 16, 32]
    frame_stride: 1
    points_per_frame: 32
    simulator_width: 16
    simulator_blocks: 1
    simulator_time_patch: 1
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
    frame_stride: 4        # 7 observed frames of 64 points per context: the encoder costs ~3x
    points_per_frame: 64   # less than on 13 frames of 128, at no measured loss of accuracy
    simulator_width: 48
    simulator_blocks: 8
    simulator_time_patch: 8  # 7 latent frames in the blocks: a PEACH step ~25 % cheaper than
                             # at 4, and lower error per minute of training
    batch_size: 2
    max_steps: 10000  # ~33 min of PEACH training on 2 CPU cores (docs/results/deforming_block_demo.md)
    val_every: 500
    max_val_targets: 2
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
    simulator_time_patch: 1  # MaNGO's layout, as the paper trains it
    batch_size: 1
    max_steps: 500000
    val_every: 5000
    max_val_targets: null
    max_test_targets: null
    sdf_queries: 256
    context_max: 8
    test_context_sizes: [1, 2, 3, 4, 5, 6, 7, 8]
