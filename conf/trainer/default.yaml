max_steps: ${sizes.max_steps}
batch_size: ${sizes.batch_size}
val_every: ${sizes.val_every}      # optimiser steps between validations
checkpoint_every: ${.val_every}    # steps between writes of checkpoints/last.ckpt (and the last step)
lr: ${sizes.lr}
weight_decay: ${preset.weight_decay}
lr_schedule: cosine                # cosine | constant
grad_clip: 0.5                     # MaNGO's clipping
ema_decay: ${sizes.ema_decay}      # weights' moving average for val/test; null: off
context_min: 1                     # C ~ U{context_min..context_max} per training batch
context_max: ${sizes.context_max}
targets_per_task: 1                # training targets per task, sharing one context encoding
max_val_targets: ${sizes.max_val_targets}    # per val task (null: all)
max_test_targets: ${sizes.max_test_targets}  # per test task (null: all)
test_context_sizes: ${sizes.test_context_sizes}
accelerator: cpu
devices: 1                         # processes per node (DDP when more than one, or num_nodes > 1)
num_nodes: 1
strategy: auto                     # auto | ddp (gloo on CPU, NCCL on GPU); docs/cluster.md
precision: 32
num_workers: 0
detect_nan: true                   # stop on a non-finite loss, naming step and tasks
progress: true
stability: true                    # test-time noise/dropout sweep and divergence fraction
