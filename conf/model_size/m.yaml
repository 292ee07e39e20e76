# @package _global_
encoder: {hparams: {token_dim: 96, tokenizer_widths: [64, 128, 256]}}
simulator: {hparams: {width: 64, n_blocks: 10}}
model_size_name: m
