# Seconds-long runs for tests.
name: tiny
data: tiny      # which generated dataset preset to read
lr: 1.0e-3
weight_decay: 1.0e-4
