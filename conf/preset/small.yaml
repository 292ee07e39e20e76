# The CPU benchmark scale (this machine: 2 cores, no GPU).
name: small
data: small
lr: 1.0e-3      # higher than the paper's: a CPU run sees ~100x fewer steps
weight_decay: 1.0e-4
