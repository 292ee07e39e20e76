# The paper's sizes and optimiser (its appendix: AdamW, lr 5e-5, weight decay 1e-4); needs a GPU.
name: paper
data: paper
lr: 5.0e-5
weight_decay: 1.0e-4
