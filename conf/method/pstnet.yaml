# @package _global_
# PSTNet point spatio-temporal encoder + MaNGO simulator, parameter aux loss (paper).
defaults:
  - override /encoder: pstnet
  - override /aggregator: softmax
  - override /simulator: mango
  - override /aux: param
method_name: pstnet
# how reports show it (peach/methods.py): label, colour (blue), column order
method_style: {label: "PSTNet enc.", color: "#4e79a7", order: 1}
