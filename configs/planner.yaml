# Planner pretraining with A2C (SPEC §4): python -m ltl_torchrl.trainer --config-name planner
# Every value of the schema (ltl_torchrl/trainer/planner.py: Config) is named here once.
defaults:
  - hydra_defaults
  - _self_

stage: planner
seed: 0
threads: 1

env:
  n_envs: 128
  max_nodes: 48
  class_max_size: 16
  general_max_size: 10
  p_general: 0.3
  class_weights: null
  formulas: null
  heldout_fraction: 0.1
  max_formulas: 8192
  horizon: 20

model:
  obs_hidden: 64
  rnn_hidden: 64
  out_state: 32
  detach_state: false

collector:
  kind: single
  frames_per_batch: 2048
  total_frames: -1
  num_workers: 2
  device: cpu

loss:
  gamma: 0.9
  lmbda: 0.95
  entropy_coeff: 0.1
  critic_coeff: 0.5
  loss_critic_type: l2
  normalize_advantage: false
  bptt: true

optim:
  name: rmsprop
  lr: 1.0e-3
  alpha: 0.99
  eps: 1.0e-5
  max_grad_norm: 0.5
  anneal_lr: false

train:
  total_frames: 2000000
  minibatches: 1
  entropy_coeff_final: null

eval:
  interval: 25
  per_class: 100
  general: 200
  seed: 2020

logger:
  wandb: true
  wandb_mode: offline
  project: ltl_torchrl
  tensorboard: false

run:
  root: runs
  name: planner
  checkpoint_interval: 10
  resume: true
  export: checkpoints/planner.pt
