# @package _global_
# PEACH with each auxiliary-loss setting.   peach-train -m experiment=ablation_aux
defaults:
  - override /hydra/launcher: peach_local
experiment_name: ablation_aux
hydra:
  sweeper:
    params:
      method: peach
      aux: none,sdf,param,both
      seed: 0,1,2,3
