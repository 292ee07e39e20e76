# Deforming Block (2D): trapezoid block, rigid circular collider, Poisson ratio varies.
name: deforming_block
dim: 2
mgn_noise: 7.0e-4     # MeshGraphNets training noise (normalised coordinates; paper: 7e-4)
collider_radius: 1.0  # collider-object graph edges: within this many median edge lengths


# Sizes that differ from the preset's table (conf/preset/<preset>.yaml): the small size is
# the sizing rule's choice (docs/results/benchmark.md, "Model size"), with the encoder on
# 7 frames of 64 points and the simulator on 8-frame time patches, so that 10,000 steps fit
# in ~33-40 minutes of PEACH training (docs/results/deforming_block_demo.md); the
# benchmark's runs of this size are in docs/results/benchmark.md.
sizes:
  small:
    frame_stride: 4
    points_per_frame: 64
    simulator_time_patch: 8
    max_steps: 10000
    val_every: 500
    lr: 2.0e-3         # the best of 1e-3, 2e-3 and 3e-3 in 1,000-step runs
    ema_decay: 0.998   # validate and test the weights' average over ~500 steps: ~7 % lower MSE
