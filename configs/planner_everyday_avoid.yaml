# The everyday planner, second stage (docs/planner.md "Sequencing, until and avoidance"):
#   python -m ltl_torchrl.trainer --config-name planner_everyday         # first stage, ~35 min
#   python -m ltl_torchrl.trainer --config-name planner_everyday_avoid   # ~35 min on 2 cores
# From the first stage's export, avoidance (F a & G !b) drawn at weight 4 instead of 1.5, one
# imitation epoch over new demonstrations of that mix, then two DAgger rounds.
# checkpoints/planner-everyday.pt is this run's export, copied.
defaults:
  - planner_everyday
  - _self_

model:
  init: runs/planner-everyday/planner.pt

env:
  class_weights: {avoid: 4}

imitation:
  epochs: 1

dagger:
  rounds: 2

run:
  name: planner-everyday-avoid
