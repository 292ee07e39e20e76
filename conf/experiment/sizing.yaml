# @package _global_
# PEACH (and its MaNGO simulator) at four model sizes.   peach-train -m experiment=sizing
defaults:
  - override /hydra/launcher: peach_local
experiment_name: sizing
hydra:
  sweeper:
    params:
      method: peach
      model_size: xs,s,m,l
      seed: 0,1
