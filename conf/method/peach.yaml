# @package _global_
defaults:
  - override /encoder: peach
  - override /aggregator: softmax
  - override /simulator: mango
  - override /aux: both
method_name: peach
# how reports show it (peach/methods.py): label, colour (orange: the paper's method), column order
method_style: {label: "PEACH", color: "#f28e2b", order: 0}
