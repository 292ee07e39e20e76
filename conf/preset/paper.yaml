# The paper's sizes and optimiser (its appendix: AdamW, lr 5e-5, weight decay 1e-4); needs a GPU.
name: paper
data: paper
weight_decay: 1.0e-4

# Model sizes and schedule at this preset; a scene file overrides only what differs
# (conf/scene/<scene>.yaml, sizes.<preset>). Encoder, simulator and trainer configs read
# them as ${sizes.*}.
sizes:
  latent_dim: 128
  encoder_width: 128
  tokenizer_widths: [128, 256, 512]
  frame_stride: 1
  points_per_frame: null
  pstnet_radius: 0.1             # PSTNet ball radius (normalised units; the paper's value)
  simulator_width: 128
  simulator_blocks: 15
  simulator_kernel: 7  # temporal kernel (the public MaNGO code's)
  simulator_mlp_layers: 1  # one Linear + activation per edge/node update, as MaNGO: 3.01M parameters
  batch_size: 1
  max_steps: 500000
  lr: 5.0e-5  # the paper's (AdamW)
  ema_decay: null  # weights' moving average for val/test (e.g. 0.998); null: off
  aux_weight: 1.0  # factor on the aux losses' scales (conf/aux/*.yaml)
  aux_start_step: 0  # the aux losses count from this optimiser step on
  aux_ramp_steps: 0  # ... ramping linearly to full weight over this many steps
  val_every: 5000
  max_val_targets: null
  max_test_targets: null
  sdf_queries: 256
  context_max: 8
  test_context_sizes: [1, 2, 3, 4, 5, 6, 7, 8]
