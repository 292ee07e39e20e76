# The out-of-distribution Deforming Block split at the paper scale (data: paper_ood).
defaults:
  - paper
  - _self_

data: paper_ood
