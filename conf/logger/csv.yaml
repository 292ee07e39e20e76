wandb: false
csv: true
project: peach
entity: null
