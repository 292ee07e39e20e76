# @package _global_
# No context with the step-based MeshGraphNets simulator.
defaults:
  - override /encoder: none
  - override /aggregator: mean
  - override /simulator: mgn
  - override /aux: none
method_name: no_context_mgn
# how reports show it (peach/methods.py): label, colour (pink), column order
method_style: {label: "No Context (MGN)", color: "#ff9da7", order: 7}
