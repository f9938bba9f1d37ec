# The supervised parser of everyday phrasing (docs/parser.md "Everyday phrasing"):
#   python -m ltl_torchrl.data generate --variant everyday --out data/everyday
#   python -m ltl_torchrl.trainer --config-name parser_everyday    # ~35 min on 2 cores
# Gold formulas of data/everyday (variant/parser/everyday.yaml) and 4,300 more pairs from its
# grammar (docs/spec.md §3.8), every word read in its sentence by the frozen all-MiniLM-L6-v2
# encoder (the `minilm` extra), 8 epochs.
# checkpoints/parser-supervised-everyday.pt is this run's export, copied.
defaults:
  - parser
  - override variant: everyday
  - _self_

data:
  paraphrases: 4300

optim:
  epochs: 8

model:
  emb_dim: 384              # MiniLM's hidden size
  embeddings: minilm

run:
  name: parser-everyday
  max_minutes: 60
  export: ${run.root}/${run.name}/parser.pt
