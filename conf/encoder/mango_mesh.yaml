# MaNGO's mesh-context encoder on ground-truth context meshes (privileged information).
name: mango_mesh
hparams:
  width: ${sizes.encoder_width}
  # displacements in units of the scene's RMS displacement (a number: divide by it instead)
  displacement_scale: auto
