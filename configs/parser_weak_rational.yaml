# The released weakly supervised parser checkpoints/parser-weak.pt (machine), the parser that
# `make run` trains; parser_weak_open.yaml builds the open release on it (docs/weak.md
# "Recipe"):
#   python -m ltl_torchrl.trainer --config-name parser_weak_rational [seed=0] [key=value ...]
# IML + generator from the demonstrations only (method/iml.yaml) with the rational reward, named
# objects, mined memory and lexicon of weak/rational_lexicon.yaml. The export stays in runs/:
# releasing is a copy.
defaults:
  - parser_weak
  - override weak: rational_lexicon
  - _self_

run:
  name: parser-weak
  export: ${run.root}/${run.name}/parser.pt
