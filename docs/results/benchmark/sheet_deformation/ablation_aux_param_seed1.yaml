scene:
  name: sheet_deformation
  dim: 3
  mgn_noise: 0.0005
  collider_radius: 1.0
  sizes:
    small:
      simulator_time_patch: 10
      max_steps: 10000
      val_every: 500
      lr: 0.002
      ema_decay: 0.998
      aux_start_step: 3000
      aux_ramp_steps: 1000
preset:
  name: small
  data: small
  weight_decay: 0.0001
  sizes:
    latent_dim: 64
    encoder_width: 64
    tokenizer_widths:
    - 32
    - 64
    - 128
    frame_stride: 2
    points_per_frame: 128
    pstnet_radius: auto
    simulator_width: 48
    simulator_blocks: 8
    simulator_kernel: 7
    simulator_mlp_layers: 2
    batch_size: 2
    max_steps: 2000
    lr: 0.001
    ema_decay: null
    aux_weight: 1.0
    aux_start_step: 0
    aux_ramp_steps: 0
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
encoder:
  name: peach
  hparams:
    tau: 16.0
    fps_ratio: 0.1
    patch_size: 16
    n_frequencies: 8
    n_heads: 4
    n_layers: 1
    token_dim: 64
    tokenizer_widths:
    - 32
    - 64
    - 128
    frame_stride: 2
    points_per_frame: 128
aggregator:
  name: softmax
  hparams: {}
simulator:
  name: mango
  hparams:
    width: 48
    n_blocks: 8
    kernel_size: 7
    mlp_layers: 2
    decoder_layers: 2
    time_dim: 32
    output_scale: null
    normalize_inputs: true
    time_patch: 10
    latent_init: default
aux:
  name: param
  weight: 1.0
  start_step: 3000
  ramp_steps: 1000
  losses:
    param:
      scale: 0.02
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
method_style:
  label: PEACH
  color: '#f28e2b'
  order: 0
trainer:
  max_steps: 10000
  batch_size: 2
  val_every: 500
  checkpoint_every: 500
  lr: 0.002
  weight_decay: 0.0001
  lr_schedule: cosine
  grad_clip: 0.5
  ema_decay: 0.998
  context_min: 1
  context_max: 8
  targets_per_task: 1
  max_val_targets: 2
  max_test_targets: null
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
  num_nodes: 1
  strategy: auto
  precision: 32
  num_workers: 0
  detect_nan: true
  progress: true
  stability: true
logger:
  wandb: false
  csv: true
  project: peach
  entity: null
seed: 1
data_dir: data
data_jobs: 1
experiment_name: ablation_aux
ckpt_path: null
resume: true
num_threads: 1
jobs: 2
skip_existing: true
model_size_name: default
sizes:
  latent_dim: 64
  encoder_width: 64
  tokenizer_widths:
  - 32
  - 64
  - 128
  frame_stride: 2
  points_per_frame: 128
  pstnet_radius: auto
  simulator_width: 48
  simulator_blocks: 8
  simulator_kernel: 7
  simulator_mlp_layers: 2
  batch_size: 2
  max_steps: 10000
  lr: 0.002
  ema_decay: 0.998
  aux_weight: 1.0
  aux_start_step: 3000
  aux_ramp_steps: 1000
  val_every: 500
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
  simulator_time_patch: 10
