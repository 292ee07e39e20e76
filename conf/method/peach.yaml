# @package _global_
defaults:
  - override /encoder: peach
  - override /aggregator: softmax
  - override /simulator: mango
  - override /aux: both
method_name: peach
