scene:
  name: deforming_block
  dim: 2
  mgn_noise: 0.0007
  collider_radius: 1.0
  sizes:
    small:
      frame_stride: 4
      points_per_frame: 64
      simulator_time_patch: 8
      max_steps: 10000
      val_every: 500
      lr: 0.002
      ema_decay: 0.998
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
  name: mango_mesh
  hparams:
    width: 64
    displacement_scale: auto
aggregator:
  name: max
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
    time_patch: 8
    latent_init: default
aux:
  name: param
  weight: 1.0
  start_step: 0
  ramp_steps: 0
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
method_name: mango
method_style:
  label: MaNGO (mesh ctx)
  color: '#b07aa1'
  order: 3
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
experiment_name: main_results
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
  frame_stride: 4
  points_per_frame: 64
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
  aux_start_step: 0
  aux_ramp_steps: 0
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
  simulator_time_patch: 8
