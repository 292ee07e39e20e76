# @package _global_
# Oracle parameters with the step-based MeshGraphNets simulator.
defaults:
  - override /encoder: oracle
  - override /aggregator: mean
  - override /simulator: mgn
  - override /aux: none
method_name: oracle_mgn
# how reports show it (peach/methods.py): label, colour (grey), column order
method_style: {label: "Oracle (MGN)", color: "#8c8c8c", order: 6}
