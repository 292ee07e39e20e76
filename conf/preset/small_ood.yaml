# The out-of-distribution Deforming Block split at the small scale (data: small_ood).
defaults:
  - small
  - _self_

data: small_ood
