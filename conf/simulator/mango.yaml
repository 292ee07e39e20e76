# MaNGO trajectory simulator: the whole trajectory in one pass (sizes from the scene).
name: mango
hparams:
  width: ${sizes.simulator_width}
  n_blocks: ${sizes.simulator_blocks}
  kernel_size: ${sizes.simulator_kernel}
  mlp_layers: ${oc.select:sizes.simulator_mlp_layers,2}  # per edge/node update
  decoder_layers: 2  # output MLP: Linear, act, Linear (hidden width = width), as MaNGO
  time_dim: 32
  output_scale: null  # the training split's RMS displacement (ModelSpec.disp_scale); 1.0: unscaled
  normalize_inputs: true    # standardise velocities/loads and edge geometry (online, MGN-style;
                            # the class default false keeps older checkpoints loading)
  # frames per latent frame in the blocks (time_patch.py); 1 where the scene sets none
  time_patch: ${oc.select:sizes.simulator_time_patch,1}
  # input weights of the latent: default (drawn with the input layer) or zero (the
  # conditioned simulator starts as the unconditioned one)
  latent_init: ${oc.select:sizes.simulator_latent_init,default}
