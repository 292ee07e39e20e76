# @package _global_
# PEACH with each auxiliary-loss setting.   peach-train -m experiment=ablation_aux
defaults:
  - override /hydra/launcher: joblib
experiment_name: ablation_aux
hydra:
  launcher:
    n_jobs: ${jobs}
  sweeper:
    params:
      method: peach
      aux: none,sdf,param,both
      seed: 0,1,2,3
