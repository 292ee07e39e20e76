# @package _global_
# The main job of `make demo`: PEACH (aux=both) and No Context on the small Deforming Block
# data, at the scene's small default (conf/scene/deforming_block.yaml: lr 2e-3, weight
# average 0.998, 10,000 steps).
experiment_name: demo
