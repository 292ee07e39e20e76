# The paper's sizes and optimiser (FACTS.md); needs a GPU.
name: paper
data: paper
lr: 5.0e-5
weight_decay: 1.0e-4
