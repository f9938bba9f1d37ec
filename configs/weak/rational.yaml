# @package _global_
# weak=rational: the released open-split weak parser's (checkpoints/parser-weak-open.pt,
# docs/weak.md "Recipe") reward and memory, from the demonstrations only: the shortest-path
# demonstrator's likelihood (data/demonstrators.py), the objects each word names learned from
# where the demonstrations go, the memory seeded by specification mining over them
# (ltl/mining.py), the exported epoch chosen by validation reward.
weak:
  reward: rational          # R(z, E): the rational demonstrator's likelihood (no planner read)
  early_factor: 0.01        # a formula that already holds before a demonstration ends: x 0.01
  named_atoms: true         # the words name the objects: mined over them first, and the
                            #   parser's beam puts formulas naming them all first
  mine: 16                  # mined formulas per command seeding the memory
  select: reward            # exported epoch: best validation reward

run:
  max_minutes: 11           # + setup, data, eval: `make run` within 20 minutes on 2 cores
