name: sdf
losses:
  sdf: {scale: 0.5, max_queries: "${sizes.sdf_queries}", hidden: "${sizes.encoder_width}", query_frames: encoder}
