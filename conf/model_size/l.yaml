# @package _global_
# The paper's widths (token 128, tokenizer 128/256/512, MaNGO 128 x 15).
encoder: {hparams: {token_dim: 128, tokenizer_widths: [128, 256, 512]}}
simulator: {hparams: {width: 128, n_blocks: 15}}
model_size_name: l
