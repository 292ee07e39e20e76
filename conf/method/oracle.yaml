# @package _global_
# Oracle: the simulator gets the true parameters at every node and step.
defaults:
  - override /encoder: oracle
  - override /aggregator: mean
  - override /simulator: mango
  - override /aux: none
method_name: oracle
# how reports show it (peach/methods.py): label, colour (near black), column order
method_style: {label: "Oracle", color: "#222222", order: 4}
