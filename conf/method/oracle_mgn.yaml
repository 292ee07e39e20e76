# @package _global_
# Oracle parameters with the step-based MeshGraphNets simulator.
defaults:
  - override /encoder: oracle
  - override /aggregator: mean
  - override /simulator: mgn
  - override /aux: none
method_name: oracle_mgn
