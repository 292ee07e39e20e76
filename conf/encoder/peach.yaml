# PEACH 4D space-time point-patch encoder (paper defaults; sizes from the scene).
name: peach
hparams:
  tau: 16.0
  fps_ratio: 0.1
  patch_size: 16
  n_frequencies: 8
  n_heads: 4
  n_layers: 1
  token_dim: ${sizes.encoder_width}
  tokenizer_widths: ${sizes.tokenizer_widths}
  frame_stride: ${sizes.frame_stride}
  points_per_frame: ${sizes.points_per_frame}
