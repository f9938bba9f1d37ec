# The weakly supervised parser on the everyday variant (docs/parser.md "Everyday phrasing"):
#   python -m ltl_torchrl.trainer --config-name parser_weak_everyday
# The open release's recipe (weak/rational.yaml: rational reward, named atoms, mining; no
# lexicon) on data/everyday (variant/parser/everyday.yaml), with sequencing and until terms in
# the mined hypothesis space.
defaults:
  - parser_weak_rational
  - override weak: rational
  - override variant: everyday
  - _self_

weak:
  mine_constructions: true  # mined terms also F (a & F b) and a U b

run:
  name: parser-weak-everyday
  max_minutes: 20
