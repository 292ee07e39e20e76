# @package _global_
# The main job of `make demo`: PEACH (aux=both) and No Context on the small Deforming Block data.
experiment_name: demo
trainer:
  lr: 2.0e-3   # the best of 1e-3, 2e-3 and 3e-3 in 1,000-step runs (normalised inputs and outputs)
  ema_decay: 0.998  # validate and test the weights' average over ~500 steps: ~7 % lower MSE
