# logger=online: wandb online (CSV beside it).
wandb_mode: online
