# MeshGraphNets: step-based, trained on one-step targets with noise, rolled out autoregressively.
name: mgn
hparams:
  width: ${sizes.simulator_width}
  n_blocks: ${sizes.simulator_blocks}
  noise_std: ${scene.mgn_noise}
  steps_per_sample: 4
  activation: leaky_relu
