# @package _global_
# GNN point-cloud encoder (per-frame patch tokens on a space-time graph) + MaNGO simulator.
defaults:
  - override /encoder: gnn
  - override /aggregator: softmax
  - override /simulator: mango
  - override /aux: param
method_name: gnn
# how reports show it (peach/methods.py): label, colour (green), column order
method_style: {label: "GNN enc.", color: "#59a14f", order: 2}
