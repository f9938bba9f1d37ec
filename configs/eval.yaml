# Evaluation stage (docs/spec.md §6):
#   python -m ltl_torchrl.trainer --config-name eval [key=value ...]
# Every key is checked against ltl_torchrl/eval/stage.py:Config (unknown keys fail).
defaults:
  - hydra_defaults
  - _self_

stage: eval
checkpoint: checkpoints/parser-supervised.pt   # relative paths are from the repo root
split: data/machine/test.jsonl
planner: checkpoints/planner.pt   # for Plan; skipped (with a note) when the file is missing
decode: beam                      # beam | greedy
beam: 10
random: true                      # add the Random baseline row
classes: true                     # per-class rows in eval.md and report.md (the summary:
                                  # overall rows)
seed: 0
threads: 1

run:
  root: runs
  name: eval                      # -> runs/eval/{eval.json,eval.md}
