# PSTNet (4-layer variant) point spatio-temporal convolutions, pooled to one latent (paper).
name: pstnet
hparams:
  radius: 0.1
  n_samples: 16
  frame_stride: ${sizes.frame_stride}
  points_per_frame: ${sizes.points_per_frame}
