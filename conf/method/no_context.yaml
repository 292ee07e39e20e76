# @package _global_
defaults:
  - override /encoder: none
  - override /aggregator: mean
  - override /simulator: mango
  - override /aux: none
method_name: no_context
