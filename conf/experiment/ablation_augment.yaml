# @package _global_
# PEACH with and without point-cloud augmentation.   peach-train -m experiment=ablation_augment
defaults:
  - override /hydra/launcher: joblib
experiment_name: ablation_augment
hydra:
  launcher:
    n_jobs: ${jobs}
  sweeper:
    params:
      method: peach
      augment: default,none
      seed: 0,1,2,3
