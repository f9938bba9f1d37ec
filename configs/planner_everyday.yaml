# The released planner taught the everyday grammar's constructions (docs/planner.md
# "Sequencing and until"):
#   python -m ltl_torchrl.trainer --config-name planner_everyday   # ~25 min on 2 cores
# checkpoints/planner.pt imitates oracle demonstrations of a mix that adds sequencing
# (F (a & F b)) and until (a U b) to the six classes and the general formulas, then one DAgger
# round; the held-out sets gain 100 formulas of each construction. The export stays in runs/.
defaults:
  - planner_more
  - _self_

model:
  init: checkpoints/planner.pt

env:
  class_weights: {safety: 1, guarantee: 1, obligation: 1, recurrence: 1, persistence: 1,
                  reactivity: 1, sequence: 1.5, until: 3}

imitation:
  demos: 60000
  epochs: 2

dagger:
  rounds: 1
  init: ""

eval:
  constructions: 100

run:
  name: planner-everyday
  export: ${run.root}/${run.name}/planner.pt
