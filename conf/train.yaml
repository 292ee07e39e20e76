# peach-train: train and evaluate one model (Hydra; add -m for sweeps).
#   peach-train scene=deforming_block method=peach aux=both preset=small seed=0
#   peach-train -m aux=none,sdf,param,both seed=0,1,2,3
# `method` sets encoder/aggregator/simulator/aux together; each can still be overridden.
defaults:
  - scene: deforming_block
  - preset: small
  - encoder: peach
  - aggregator: softmax
  - simulator: mango
  - aux: both
  - augment: default
  - method: peach
  - trainer: default
  - logger: default
  - _self_             # before the groups below, so they may override its values
  - model_size: null
  - experiment: null

seed: 0
data_dir: data            # datasets live in <data_dir>/<scene>/<preset.data>/<split>.h5
data_jobs: 2              # processes used to build missing data
experiment_name: default  # groups runs in wandb and in runs/
ckpt_path: null           # resume from this local checkpoint (default: the run's own last.ckpt)
resume: true              # a killed run of the same configuration continues from its last.ckpt
num_threads: 1            # torch intra-op threads (1 was fastest on the 2-core CPU)
jobs: 2                   # parallel jobs of a sweep with the joblib launcher (experiments)
skip_existing: true       # a run whose metrics.json exists is not trained again
model_size_name: default

# Model sizes: the preset's table with the scene's entries for that preset on top
# (peach/resolvers.py); encoder, simulator and trainer configs read from here.
sizes: ${peach_sizes:${preset.sizes},${oc.select:scene.sizes.${preset.name},null}}

hydra:
  run:
    # readable name + any other override (peach/training/identity.py: run_suffix)
    dir: runs/${experiment_name}/${scene.name}/${hydra:runtime.choices.method}_aux-${hydra:runtime.choices.aux}_seed${seed}${peach_run_suffix:${hydra:job.override_dirname}}
  # No timestamp: re-running a sweep finds its finished jobs and skips them.
  sweep:
    dir: multirun/${experiment_name}
    subdir: ${hydra.job.override_dirname}
  job:
    chdir: false
    config:
      override_dirname:
        exclude_keys: [experiment, data_dir, data_jobs, jobs, logger, trainer.progress,
                       skip_existing, num_threads, hydra.sweep.dir, hydra.run.dir, ckpt_path,
                       resume, experiment_name]
  job_logging:
    root:
      level: INFO
  help:
    app_name: peach-train
    header: |
      peach-train: train and evaluate an in-context simulator; writes metrics.json, the
      resolved config.yaml and checkpoints to the run directory.
      Usage: peach-train scene=<name> method=<peach|no_context> aux=<none|sdf|param|both>
             preset=<tiny|small|paper> seed=<int> data_dir=<dir> [group=option ...] [key=value ...]
      Sweeps: peach-train -m aux=none,sdf,param,both seed=0,1,2,3
