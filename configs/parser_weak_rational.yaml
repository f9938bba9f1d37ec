# The released weakly supervised parser checkpoints/parser-weak.pt (machine), the parser that
# `make run` trains, and without the lexicon (weak.lexicon=0 weak.weighting=uniform
# weak.memory_keep=0 data.dir=data/open) checkpoints/parser-weak-open.pt (docs/weak.md "Recipe"):
#   python -m ltl_torchrl.trainer --config-name parser_weak_rational [seed=0] [key=value ...]
# IML + generator from the demonstrations only: the rational demonstrator's reward
# (data/demonstrators.py), the objects each word names learned from where the demonstrations
# go, the memory seeded by specification mining over them (ltl/mining.py), the reward's ties
# broken by a word-alignment lexicon (models/lexicon.py), the exported epoch chosen by
# validation reward. The export stays in runs/: releasing is a copy.
defaults:
  - parser_weak
  - _self_

weak:
  reward: rational          # R(z, E): the shortest-path demonstrator's likelihood
  early_factor: 0.01        # a formula that already holds before a demonstration ends: x 0.01
  named_atoms: true         # the words name the objects: mined over them first, and the
                            #   parser's beam puts formulas naming them all first
  mine: 16                  # mined formulas per command seeding the memory
  memory_keep: 8            # accepted formulas kept per command (by reward) ...
  lexicon: 1.0              # ... ordered by log R + log p(x | z) of the lexicon
  weighting: best           # the parser trains on each command's first formula
  select: reward            # exported epoch: best validation reward

run:
  name: parser-weak
  export: ${run.root}/${run.name}/parser.pt
  max_minutes: 11           # + setup, data, eval: make run within 20 minutes on 2 cores
