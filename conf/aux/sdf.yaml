name: sdf
weight: ${sizes.aux_weight}  # multiplies every loss's scale below (per scene: conf/scene/<scene>.yaml)
losses:
  sdf: {scale: 0.5, max_queries: "${sizes.sdf_queries}", hidden: "${sizes.encoder_width}", query_frames: encoder}
