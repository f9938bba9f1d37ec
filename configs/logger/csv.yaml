# logger=csv: the CSV scalars only (no wandb).
wandb: false
