# The released weakly supervised parser: checkpoints/parser-weak.pt (machine) and
# checkpoints/parser-weak-open.pt (data.dir=data/open run.name=parser-weak-open), and the parser
# that `make run` trains (docs/weak.md "Recipe"):
#   python -m ltl_torchrl.trainer --config-name parser_weak_rational [seed=0] [key=value ...]
# IML + generator from the demonstrations only: the rational demonstrator's reward
# (data/demonstrators.py), the memory seeded by specification mining (ltl/mining.py), the
# exported epoch chosen by validation reward. The export stays in runs/: releasing is a copy.
defaults:
  - parser_weak
  - _self_

weak:
  reward: rational          # R(z, E): the shortest-path demonstrator's likelihood
  early_factor: 0.01        # a formula that already holds before a demonstration ends: x 0.01
  mine: 16                  # mined formulas per command seeding the memory
  select: reward            # exported epoch: best validation reward

run:
  name: parser-weak
  export: ${run.root}/${run.name}/parser.pt
  max_minutes: 11           # + setup, data, eval: make run within 20 minutes on 2 cores
