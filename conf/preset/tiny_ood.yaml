# The out-of-distribution Deforming Block split at the tiny scale (data: tiny_ood).
defaults:
  - tiny
  - _self_

data: tiny_ood
