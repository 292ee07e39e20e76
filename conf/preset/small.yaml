# The CPU benchmark scale (this machine: 2 cores, no GPU).
name: small
data: small
weight_decay: 1.0e-4

# Model sizes and schedule at this preset; a scene file overrides only what differs
# (conf/scene/<scene>.yaml, sizes.<preset>). Encoder, simulator and trainer configs read
# them as ${sizes.*}.
sizes:
  latent_dim: 64
  encoder_width: 64
  tokenizer_widths: [32, 64, 128]
  frame_stride: 2
  points_per_frame: 128
  pstnet_radius: auto            # PSTNet ball radius: 2 point spacings at the encoder's cloud size
  simulator_width: 48
  simulator_blocks: 8
  simulator_kernel: 7  # temporal kernel of the MaNGO blocks
  simulator_mlp_layers: 2  # Linears per edge/node update (a hidden layer; MaNGO's code: 1)
  batch_size: 2
  max_steps: 2000
  lr: 1.0e-3  # higher than the paper's: a CPU run sees ~100x fewer steps
  ema_decay: null  # weights' moving average for val/test (e.g. 0.998); null: off
  aux_weight: 1.0  # factor on the aux losses' scales (conf/aux/*.yaml)
  aux_start_step: 0  # the aux losses count from this optimiser step on
  aux_ramp_steps: 0  # ... ramping linearly to full weight over this many steps
  val_every: 200
  max_val_targets: 2
  max_test_targets: null
  sdf_queries: 128
  context_max: 8
  test_context_sizes: [1, 2, 3, 4, 5, 6, 7, 8]
