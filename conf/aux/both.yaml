name: both
losses:
  param: {scale: 0.02}
  sdf: {scale: 0.5, max_queries: "${sizes.sdf_queries}"}
