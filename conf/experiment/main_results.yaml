# @package _global_
# Every method x scene x seed (paper: 4 seeds).   peach-train -m experiment=main_results [jobs=2]
# One scene: peach-train -m experiment=main_results scene=deforming_block
defaults:
  - override /hydra/launcher: peach_local
experiment_name: main_results
hydra:
  sweeper:
    params:
      scene: deforming_block,sheet_deformation,bending_beam,trampoline
      method: peach,pstnet,gnn,mango,oracle,no_context,oracle_mgn,no_context_mgn
      seed: 0,1,2,3
