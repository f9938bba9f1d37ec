# Dataset stage (docs/spec.md §3): python -m ltl_torchrl.trainer --config-name data [key=value ...]
defaults:
  - hydra_defaults
  - _self_

stage: data
out: data/${variant}        # relative paths are from the repo root
variant: machine            # machine | open | everyday
seed: 0
num_commands: 1000
demos: 3
negation: false
overwrite: false
threads: 1
