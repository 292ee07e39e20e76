# MaNGO trajectory simulator: the whole trajectory in one pass (sizes from the scene).
name: mango
hparams:
  width: ${sizes.simulator_width}
  n_blocks: ${sizes.simulator_blocks}
  kernel_size: 7
  time_dim: 32
