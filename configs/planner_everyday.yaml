# The released planner taught the everyday grammar's constructions (docs/planner.md
# "Sequencing and until"):
#   python -m ltl_torchrl.trainer --config-name planner_everyday   # ~25 min on 2 cores
# checkpoints/planner.pt imitates oracle demonstrations of the everyday mix
# (variant/planner/everyday.yaml: sequencing F (a & F b) and until a U b beside the six classes
# and the general formulas), 2 epochs, then one DAgger round; the held-out sets gain 100
# formulas of each construction. The export stays in runs/.
defaults:
  - planner_more
  - override variant: everyday
  - _self_

model:
  init: checkpoints/planner.pt

imitation:
  demos: 60000

dagger:
  rounds: 1
  init: ""

run:
  name: planner-everyday
  export: ${run.root}/${run.name}/planner.pt
