scene:
  name: deforming_block
  dim: 2
  mgn_noise: 0.0007
  collider_radius: 1.0
  sizes:
    tiny:
      latent_dim: 16
      encoder_width: 16
      tokenizer_widths:
      - 16
      - 16
      - 32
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
      test_context_sizes:
      - 1
      - 2
    small:
      latent_dim: 64
      encoder_width: 64
      tokenizer_widths:
      - 32
      - 64
      - 128
      frame_stride: 2
      points_per_frame: 128
      simulator_width: 48
      simulator_blocks: 8
      batch_size: 2
      max_steps: 2000
      val_every: 200
      max_val_targets: 2
      max_test_targets: null
      sdf_queries: 128
      context_max: 8
      test_context_sizes:
      - 1
      - 2
      - 3
      - 4
      - 5
      - 6
      - 7
      - 8
    paper:
      latent_dim: 128
      encoder_width: 128
      tokenizer_widths:
      - 128
      - 256
      - 512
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
      test_context_sizes:
      - 1
      - 2
      - 3
      - 4
      - 5
      - 6
      - 7
      - 8
preset:
  name: small
  data: small
  lr: 0.001
  weight_decay: 0.0001
encoder:
  name: peach
  hparams:
    tau: 16.0
    fps_ratio: 0.1
    patch_size: 16
    n_frequencies: 8
    n_heads: 4
    n_layers: 1
    token_dim: 32
    tokenizer_widths:
    - 16
    - 32
    - 64
    frame_stride: 2
    points_per_frame: 128
aggregator:
  name: softmax
  hparams: {}
simulator:
  name: mango
  hparams:
    width: 32
    n_blocks: 4
    kernel_size: 7
    time_dim: 32
aux:
  name: both
  losses:
    param:
      scale: 0.02
      hidden: 64
    sdf:
      scale: 0.5
      max_queries: 128
      hidden: 64
augment:
  enabled: true
  noise_std:
  - 0.001
  - 0.01
  dropout_prob: 0.5
  dropout_radius:
  - 0.05
  - 0.25
  sporadic_fraction: 0.01
method_name: peach
trainer:
  max_steps: 1000
  batch_size: 2
  val_every: 250
  lr: 0.001
  weight_decay: 0.0001
  lr_schedule: cosine
  grad_clip: 0.5
  context_min: 1
  context_max: 8
  max_val_targets: 2
  max_test_targets: 2
  test_context_sizes:
  - 1
  - 2
  - 3
  - 4
  - 5
  - 6
  - 7
  - 8
  accelerator: cpu
  devices: 1
  precision: 32
  num_workers: 0
  detect_nan: true
  progress: false
  stability: true
logger:
  wandb: true
  csv: true
  project: peach
  entity: null
seed: 0
data_dir: data
data_jobs: 2
experiment_name: sizing
ckpt_path: null
num_threads: 1
jobs: 1
skip_existing: true
model_size_name: xs
sizes:
  latent_dim: 64
  encoder_width: 64
  tokenizer_widths:
  - 32
  - 64
  - 128
  frame_stride: 2
  points_per_frame: 128
  simulator_width: 48
  simulator_blocks: 8
  batch_size: 2
  max_steps: 2000
  val_every: 200
  max_val_targets: 2
  max_test_targets: null
  sdf_queries: 128
  context_max: 8
  test_context_sizes:
  - 1
  - 2
  - 3
  - 4
  - 5
  - 6
  - 7
  - 8
