# logger=wandb (the default): CSV and wandb offline
# (ltl_torchrl/trainer/loggers.py:LoggerConfig).
