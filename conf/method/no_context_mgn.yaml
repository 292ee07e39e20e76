# @package _global_
# No context with the step-based MeshGraphNets simulator.
defaults:
  - override /encoder: none
  - override /aggregator: mean
  - override /simulator: mgn
  - override /aux: none
method_name: no_context_mgn
