# @package _global_
# PEACH (and its MaNGO simulator) at four model sizes.   peach-train -m experiment=sizing
defaults:
  - override /hydra/launcher: joblib
experiment_name: sizing
hydra:
  launcher:
    n_jobs: ${jobs}
  sweeper:
    params:
      method: peach
      model_size: xs,s,m,l
      seed: 0,1
