# The supervised parser of everyday phrasing with avoidance (docs/parser.md "Avoidance"):
#   python -m ltl_torchrl.data generate --variant everyday --negation --out data/everyday-negation
#   python -m ltl_torchrl.trainer --config-name parser_everyday_negation    # ~35 min on 2 cores
# The recipe of parser_everyday.yaml on the everyday grammar with its negation switch on
# ("never X", "avoid X-ing", "Y without X-ing" => G ! X; docs/spec.md §3.7), and "!" in the
# parser's formula vocabulary (model.negation).
defaults:
  - parser_everyday
  - _self_

data:
  dir: data/everyday-negation

model:
  negation: true

run:
  name: parser-everyday-negation
