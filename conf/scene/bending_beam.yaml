# Bending Beam (2D): clamped Kelvin-Voigt cantilever under a known smooth end load (node_load);
# E, nu and tau vary per task. 100 frames, ~150 nodes (~54 at the small preset), no colliders.
name: bending_beam
dim: 2
mgn_noise: 7.0e-4     # MeshGraphNets training noise (normalised coordinates; paper: 7e-4 for the Beam)
collider_radius: 1.0  # collider-object graph edges (unused: the beam has no collider)


# Sizes: the preset's table with the Deforming Block's recipe (lr 2e-3 with cosine decay,
# weight average 0.998) on 10-frame time patches (10 latent frames for the 100-frame load
# cycle); the encoder sees 13 of the 50 observed frames at 64 points, as the block's 2D
# clouds; 16,000 steps, as the conditioned runs leave the early plateau late (~5,000 steps:
# docs/results/benchmark.md). A scene overrides entries under sizes.<preset>.
sizes:
  small:
    frame_stride: 4
    points_per_frame: 64
    simulator_time_patch: 10
    max_steps: 16000
    val_every: 500
    lr: 2.0e-3
    ema_decay: 0.998
