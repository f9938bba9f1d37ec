# An RL stage on top of the released planner (docs/planner.md "The RL stage"):
#   python -m ltl_torchrl.trainer --config-name planner_rl      # 30 min on 2 cores
# PPO from checkpoints/planner.pt with a behaviour-cloning term toward the oracle's actions
# (train.bc_coeff, a replay buffer of oracle demonstrations), a conservative step size, and
# training formulas drawn by class in proportion to planner.pt's measured held-out failure
# rate (+ 0.02): safety 35 %, obligation 12 %, recurrence and persistence 4 %, guarantee and
# reactivity 1 %. The export stays in runs/: releasing is a copy.
defaults:
  - planner_more
  - _self_

model:
  init: checkpoints/planner.pt

env:
  class_weights: {safety: 0.37, guarantee: 0.03, obligation: 0.14, recurrence: 0.06,
                  persistence: 0.06, reactivity: 0.03}

imitation:
  epochs: 0
  demos: 20000              # the behaviour-cloning term's replay buffer ...
  batch_size: 8             # ... sampled 8 demonstrations per RL minibatch

dagger:
  rounds: 0
  init: ""

loss:
  entropy_coeff: 0.01       # constant: train.entropy_coeff_final is 0.01 too

optim:
  lr: 1.0e-4

train:
  max_minutes: 30
  bc_coeff: 1.0

run:
  name: planner-rl
  export: ${run.root}/${run.name}/planner.pt
