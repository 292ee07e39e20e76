name: param
losses:
  param: {scale: 0.02}
