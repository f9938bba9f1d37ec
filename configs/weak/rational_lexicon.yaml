# @package _global_
# weak=rational_lexicon (configs/parser_weak_rational.yaml's, `make run`'s): weak=rational with
# the reward's ties broken by a word-alignment lexicon (models/lexicon.py) and long commands
# learned from short ones joined (weak.recombine): the machine release checkpoints/parser-weak.pt
# (docs/weak.md "Recipe").
defaults:
  - rational@_here_
  - _self_

weak:
  memory_keep: 8            # accepted formulas kept per command (by reward) ...
  lexicon: 1.0              # ... ordered by log R + log p(x | z) of the lexicon
  weighting: best           # the parser trains on each command's first formula
  recombine: 1000           # + 1,000 commands joined from two short ones ("A and B": z_A & z_B)
  recombine_long: false     # ... in place of the long commands' own memories

optim:
  epochs: 6                 # the release's; the budget below still stops a slower machine

run:
  max_minutes: 14           # + setup, data, eval: `make run` within 20 minutes on 2 cores
