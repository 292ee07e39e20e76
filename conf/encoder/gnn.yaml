# GNN encoder baseline: per-frame PointNet patch tokens on a space-time k-NN graph (paper).
name: gnn
hparams:
  n_centres: 52
  patch_size: 16
  token_dim: 32
  n_layers: 5
  width: ${sizes.encoder_width}
  frame_stride: ${sizes.frame_stride}
