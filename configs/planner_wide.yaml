# checkpoints/planner-wide.pt (the weak parsers' reward planner), second stage:
#   python -m ltl_torchrl.trainer --config-name planner          # first: runs/planner/dagger.pt
#   python -m ltl_torchrl.trainer --config-name planner_wide     # then this, ~70 min on 2 cores
#   python -m ltl_torchrl.trainer --config-name planner_more     # then the released planner.pt
# A student twice as wide (3.3 M parameters) trained on the first stage's 80,000 oracle
# demonstrations and its 8 rounds of window-expert labels (dagger.init, as round -1): 6 epochs
# of behaviour cloning, then one DAgger round of its own and 2 epochs (docs/planner.md).
defaults:
  - planner
  - _self_

model:
  obs_hidden: 128
  rnn_hidden: 128
  memory_hidden: 128

imitation:
  epochs: 6

dagger:
  rounds: 1
  epochs: 2
  init: runs/planner/dagger.pt  # the first stage's labelled executions

run:
  name: planner-wide
  export: checkpoints/planner-wide.pt
