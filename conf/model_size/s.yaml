# @package _global_
encoder: {hparams: {token_dim: 64, tokenizer_widths: [32, 64, 128]}}
simulator: {hparams: {width: 48, n_blocks: 8}}
model_size_name: s
