# The planner with variant=everyday (variant/everyday.yaml): the training mix adds the everyday
# grammar's sequencing (F (a & F b)), until (a U b) and avoidance (F a & G !b) to the six
# classes and the general formulas, and the held-out sets gain 100 formulas of each construction.
env:
  class_weights: {safety: 1, guarantee: 1, obligation: 1, recurrence: 1, persistence: 1,
                  reactivity: 1, sequence: 1.5, until: 3, avoid: 1.5}

eval:
  constructions: 100
