# Sheet Deformation (3D): clamped square sheet, two out-of-plane forces (node_load), E varies.
name: sheet_deformation
dim: 3
mgn_noise: 5.0e-4     # MeshGraphNets training noise (normalised coordinates; paper: 5e-4)
collider_radius: 1.0  # collider-object graph edges (this scene has no collider nodes)


# Sizes: the preset's table (conf/preset/<preset>.yaml) as it is; set by hand (no sizing
# sweep on this scene yet). A scene overrides entries under sizes.<preset>.
sizes: {}
