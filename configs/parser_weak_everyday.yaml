# The weakly supervised parser on the everyday variant (docs/parser.md "Everyday phrasing"):
#   python -m ltl_torchrl.trainer --config-name parser_weak_everyday
# The open release's recipe (rational reward, named atoms, mining; no lexicon) on
# data/everyday, with sequencing and until terms in the mined hypothesis space.
defaults:
  - parser_weak_rational
  - _self_

data:
  dir: data/everyday

model:
  max_len: 24               # three-step sequences reach 22 tokens

weak:
  mine_constructions: true  # mined terms also F (a & F b) and a U b
  lexicon: 0.0              # as parser-weak-open.pt: the memory by reward alone ...
  weighting: uniform        # ... every kept formula trained alike
  memory_keep: 0

run:
  name: parser-weak-everyday
  max_minutes: 20
