# @package _global_
# The main job of `make demo`: PEACH (aux=both) on the small Deforming Block data.
experiment_name: demo
trainer:
  lr: 2.0e-3   # with normalised inputs and outputs the simulator takes a 2x rate (1,000-step probe)
  ema_decay: 0.998  # evaluate the weights' average over ~500 steps: 7 % lower PEACH MSE (session 9)
