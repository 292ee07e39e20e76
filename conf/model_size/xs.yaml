# @package _global_
# Model-size ladder for the sizing experiment (PEACH encoder + MaNGO simulator).
encoder: {hparams: {token_dim: 32, tokenizer_widths: [16, 32, 64]}}
simulator: {hparams: {width: 32, n_blocks: 4}}
model_size_name: xs
