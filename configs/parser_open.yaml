# The supervised parser of the open-lexicon split (docs/parser.md "Open-lexicon split"):
#   python -m ltl_torchrl.trainer --config-name parser_open    # ~25 min on 2 cores
# Gold formulas of data/open (variant/parser/open.yaml) and 4,300 more pairs from its grammar,
# none with a held-out formula or phrasing (docs/spec.md §3.8), frozen GloVe, 5 epochs.
# checkpoints/parser-supervised-open.pt is this run's export, copied.
defaults:
  - parser
  - override variant: open
  - _self_

data:
  paraphrases: 4300

optim:
  epochs: 5

run:
  name: parser-open
  max_minutes: 60
  export: ${run.root}/${run.name}/parser.pt
