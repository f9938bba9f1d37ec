# Report stage: python -m ltl_torchrl.trainer --config-name report [key=value ...]
# Reads <run.root>/<run.name>/eval.json (the eval stage), writes report.md + PNGs beside it.
defaults:
  - hydra_defaults
  - _self_

stage: report
parser_run: runs/parser-supervised   # learning curve from its csv/ scalars
tracks: 3                            # execution tracks of test commands (Figure 2)
seed: 0
threads: 1

run:
  root: runs
  name: eval
