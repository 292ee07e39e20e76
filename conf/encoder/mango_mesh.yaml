# MaNGO's mesh-context encoder on ground-truth context meshes (privileged information).
name: mango_mesh
hparams:
  width: ${sizes.encoder_width}
