# The released checkpoints/planner.pt, third stage:
#   python -m ltl_torchrl.trainer --config-name planner          # runs/planner/dagger.pt
#   python -m ltl_torchrl.trainer --config-name planner_wide     # checkpoints/planner-wide.pt
#   python -m ltl_torchrl.trainer --config-name planner_more     # this, ~80 min on 2 cores
# The wide student fine-tuned on three times the oracle demonstrations (240,000 from the same
# seeded stream: almost all of the first 80,000 are the first stage's) beside the first
# stage's labelled executions: 2 epochs, then two DAgger rounds of its own with one epoch
# each. The student imitated fresh demonstrations 0.07 nats worse than its own
# (scripts/imitation_gap.py): it was short of data (docs/planner.md).
defaults:
  - planner_wide
  - _self_

model:
  init: checkpoints/planner-wide.pt  # the second stage's export

imitation:
  demos: 240000
  epochs: 2

dagger:
  rounds: 2
  epochs: 1

run:
  name: planner-more
  export: checkpoints/planner.pt
