# The experiments' launcher: joblib, `jobs` runs at once on this machine. A launcher given on
# the command line (hydra/launcher=submitit_slurm) replaces it whole.
defaults:
  - joblib

n_jobs: ${jobs}
