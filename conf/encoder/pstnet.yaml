# PSTNet (4-layer variant) point spatio-temporal convolutions, pooled to one latent (paper).
name: pstnet
hparams:
  radius: ${sizes.pstnet_radius}  # a number, or auto: radius_per_spacing point spacings
  radius_per_spacing: 2.0
  n_samples: 16
  frame_stride: ${sizes.frame_stride}
  points_per_frame: ${sizes.points_per_frame}
  position_features: false  # true: absolute coordinates as extra first-layer inputs
