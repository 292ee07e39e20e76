name: param
losses:
  param: {scale: 0.02, hidden: "${sizes.encoder_width}"}
