# @package _global_
# Every method x scene x seed (paper: 4 seeds). Scenes other than deforming_block join the
# list as their generators land.   peach-train -m experiment=main_results [jobs=2]
defaults:
  - override /hydra/launcher: joblib
experiment_name: main_results
hydra:
  launcher:
    n_jobs: ${jobs}
  sweeper:
    params:
      scene: deforming_block
      method: peach,pstnet,gnn,mango,oracle,no_context,oracle_mgn,no_context_mgn
      seed: 0,1,2,3
