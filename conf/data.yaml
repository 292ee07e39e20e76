# peach-data: generate every split of one scene.
#   peach-data scene=deforming_block preset=small data_dir=data jobs=2
defaults:
  - scene: deforming_block   # a scene config group option; registered scenes without YAML work too
  - preset: small            # tiny | small | paper (preset.data names the dataset preset)
  - _self_
  - override hydra/job_logging: disabled
  - override hydra/hydra_logging: disabled

data_dir: data           # datasets go to <data_dir>/<scene>/<preset>/<split>.h5
seed: 0                  # fixes every task and trajectory, whatever `jobs` is
jobs: 2                  # worker processes
progress: true
verify: false            # true: check every split file (checksums, shapes, values), generate nothing
shard: null              # "I/N": make shard I of N (jobs on several machines sharing data_dir)
assemble: false          # true: assemble the splits whose trajectories are all staged, generate nothing

hydra:
  run:
    dir: .
  output_subdir: null
  job:
    chdir: false
  help:
    app_name: peach-data
    header: |
      peach-data: generate a scene's train/val/test datasets (HDF5, format_version 1).
      Usage: peach-data scene=<name> preset=<tiny|small|paper> data_dir=<dir> [seed=0] [jobs=2]
      Resumable: rerun the same command after an interruption.
      Check existing files: peach-data scene=<name> preset=<p> data_dir=<dir> verify=true
      On N machines: peach-data ... shard=I/N (I = 0..N-1); the last shard assembles the files
    footer: ""
    template: |
      ${hydra.help.header}
      Options and defaults:
      $CONFIG
