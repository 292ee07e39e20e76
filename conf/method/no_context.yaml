# @package _global_
defaults:
  - override /encoder: none
  - override /aggregator: mean
  - override /simulator: mango
  - override /aux: none
method_name: no_context
# how reports show it (peach/methods.py): label, colour (red), column order
method_style: {label: "No Context", color: "#e15759", order: 5}
