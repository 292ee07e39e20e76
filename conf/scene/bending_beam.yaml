# Bending Beam (2D): clamped Kelvin-Voigt cantilever under a known smooth end load (node_load);
# E, nu and tau vary per task. 100 frames, ~150 nodes, no colliders.
name: bending_beam
dim: 2
mgn_noise: 7.0e-4     # MeshGraphNets training noise (normalised coordinates; paper: 7e-4 for the Beam)
collider_radius: 1.0  # collider-object graph edges (unused: the beam has no collider)


# Sizes: the preset's table (conf/preset/<preset>.yaml) as it is; set by hand (no sizing
# sweep on this scene yet). A scene overrides entries under sizes.<preset>.
sizes: {}
