# Training-only point-cloud augmentation (used by point-cloud encoders only).
enabled: true
noise_std: [1.0e-3, 1.0e-2]
dropout_prob: 0.5
dropout_radius: [0.05, 0.25]
sporadic_fraction: 0.01
