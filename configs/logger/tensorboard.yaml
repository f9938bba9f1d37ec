# logger=tensorboard: TensorBoard beside CSV and wandb offline.
tensorboard: true
