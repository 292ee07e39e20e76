# @package _global_
# PEACH with and without point-cloud augmentation.   peach-train -m experiment=ablation_augment
defaults:
  - override /hydra/launcher: peach_local
experiment_name: ablation_augment
hydra:
  sweeper:
    params:
      method: peach
      augment: default,none
      seed: 0,1,2,3
