# @package _global_
# Test MSE at C = 1..8 is in every run's metrics.json; this trains the context-using methods
# whose curves peach-report plots.   peach-train -m experiment=context_sweep
defaults:
  - override /hydra/launcher: peach_local
experiment_name: context_sweep
hydra:
  sweeper:
    params:
      method: peach,pstnet,gnn,mango
      seed: 0,1,2,3
