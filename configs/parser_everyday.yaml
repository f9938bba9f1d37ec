# The supervised parser of everyday phrasing (docs/parser.md "Everyday phrasing"):
#   python -m ltl_torchrl.data generate --variant everyday --out data/everyday
#   python -m ltl_torchrl.trainer --config-name parser_everyday    # ~20 min on 2 cores
# Gold formulas of data/everyday (variant/parser/everyday.yaml), every word read in its sentence
# by the frozen all-MiniLM-L6-v2 encoder (the `minilm` extra).
# checkpoints/parser-supervised-everyday.pt is this run's export, copied.
defaults:
  - parser
  - override variant: everyday
  - _self_

model:
  emb_dim: 384              # MiniLM's hidden size
  embeddings: minilm

run:
  name: parser-everyday
  max_minutes: 30
  export: ${run.root}/${run.name}/parser.pt
