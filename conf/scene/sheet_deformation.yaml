# Sheet Deformation (3D): clamped square sheet, two out-of-plane forces (node_load), E varies.
name: sheet_deformation
dim: 3
mgn_noise: 5.0e-4     # MeshGraphNets training noise (normalised coordinates; paper: 5e-4)
collider_radius: 1.0  # collider-object graph edges (this scene has no collider nodes)


# Sizes: the preset's table (conf/preset/<preset>.yaml) with the entries below overridden.
# The quasi-static ramp is smooth in time, so 10-frame patches (5 latent frames) lose little
# and make a step ~1.5x cheaper than 5-frame ones; 2,000 steps end inside the early plateau,
# before the simulator learns the response to the loads (docs/results/benchmark.md).
# The aux losses start at step 3,000 and ramp in over 1,000 steps: from step 0 they held
# PEACH on the early plateau for all 10,000 steps (2 seeds), held off both seeds learn
# the material (docs/results/benchmark.md).
sizes:
  small:
    simulator_time_patch: 10
    max_steps: 10000
    val_every: 500
    lr: 2.0e-3
    ema_decay: 0.998
    aux_start_step: 3000
    aux_ramp_steps: 1000

