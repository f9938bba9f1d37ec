# logger=wandb (the default): CSV and wandb offline
# (ltl_torchrl/train/loggers.py:LoggerConfig).
