# @package _global_
# GNN point-cloud encoder (per-frame patch tokens on a space-time graph) + MaNGO simulator.
defaults:
  - override /encoder: gnn
  - override /aggregator: softmax
  - override /simulator: mango
  - override /aux: param
method_name: gnn
