name: both
losses:
  param: {scale: 0.02, hidden: "${sizes.encoder_width}"}
  sdf: {scale: 0.5, max_queries: "${sizes.sdf_queries}", hidden: "${sizes.encoder_width}", query_frames: encoder}
