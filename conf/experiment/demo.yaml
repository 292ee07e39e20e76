# @package _global_
# The main job of `make demo`: PEACH (aux=both) on the small Deforming Block data.
experiment_name: demo
