# Seconds-long runs for tests.
name: tiny
data: tiny      # which generated dataset preset to read
weight_decay: 1.0e-4

# Model sizes and schedule at this preset; a scene file overrides only what differs
# (conf/scene/<scene>.yaml, sizes.<preset>). Encoder, simulator and trainer configs read
# them as ${sizes.*}.
sizes:
  latent_dim: 16
  encoder_width: 16
  tokenizer_widths: [16, 16, 32]
  frame_stride: 1
  points_per_frame: 32
  pstnet_radius: auto
  simulator_width: 16
  simulator_blocks: 1
  simulator_kernel: 7  # temporal kernel of the MaNGO blocks
  simulator_mlp_layers: 2  # Linears per edge/node update (a hidden layer; MaNGO's code: 1)
  batch_size: 2
  max_steps: 4
  lr: 1.0e-3  # tests
  ema_decay: null  # weights' moving average for val/test (e.g. 0.998); null: off
  aux_weight: 1.0  # factor on the aux losses' scales (conf/aux/*.yaml)
  aux_start_step: 0  # the aux losses count from this optimiser step on
  aux_ramp_steps: 0  # ... ramping linearly to full weight over this many steps
  val_every: 2
  max_val_targets: 1
  max_test_targets: 1
  sdf_queries: 16
  context_max: 2
  test_context_sizes: [1, 2]
