name: param
weight: ${sizes.aux_weight}  # multiplies every loss's scale below (per scene: conf/scene/<scene>.yaml)
losses:
  param: {scale: 0.02, hidden: "${sizes.encoder_width}"}
