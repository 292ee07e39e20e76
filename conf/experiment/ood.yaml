# @package _global_
# Deforming Block OOD split: train on the middle of the Poisson range, test on the tails.
#   peach-train -m experiment=ood
defaults:
  - override /hydra/launcher: peach_local
experiment_name: ood
hydra:
  sweeper:
    params:
      scene: deforming_block
      preset: small_ood
      method: peach,oracle,no_context
      seed: 0,1,2,3
