# wandb is offline unless WANDB_MODE=online is set in the environment (no network otherwise).
wandb: true
csv: true
project: peach
entity: null
