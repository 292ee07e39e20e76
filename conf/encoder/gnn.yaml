# GNN encoder baseline: per-frame PointNet patch tokens on a space-time k-NN graph (paper).
name: gnn
hparams:
  n_centres: 52
  patch_size: 16
  token_dim: 32
  n_layers: 5
  width: ${sizes.encoder_width}
  frame_stride: ${sizes.frame_stride}
  points_per_frame: ${sizes.points_per_frame}  # the clouds PEACH and PSTNet see
  centre_ratio: 0.1  # centres per frame: ceil(0.1 x points), at most n_centres (52 of 512)
  position_encoding: null  # 'fourier': add Fourier features of each centre's absolute position
