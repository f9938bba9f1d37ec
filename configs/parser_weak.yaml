# Weak supervision (docs/spec.md §5): python -m ltl_torchrl.trainer --config-name parser_weak
#   method=iml|reinforce  model.generator=true|false  [data.dir=data/open] [key=value ...]
# Trains from (command, demonstrations) pairs and the committed planner only: the training
# file's `formula` field is never read. The same as --config-name parser method=iml: the
# smaller parser and budget of method/iml.yaml, the paper's reward (weak/paper.yaml: the
# planner's likelihood, weak.planner).
defaults:
  - parser
  - override method: iml
  - _self_
