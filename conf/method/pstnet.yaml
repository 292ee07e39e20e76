# @package _global_
# PSTNet point spatio-temporal encoder + MaNGO simulator, parameter aux loss (paper).
defaults:
  - override /encoder: pstnet
  - override /aggregator: softmax
  - override /simulator: mango
  - override /aux: param
method_name: pstnet
