# @package _global_
# method=iml (configs/parser_weak.yaml's): weak supervision by iterative maximum likelihood, from
# (command, demonstrations) pairs and the reward only. A smaller parser than the supervised one:
# weak supervision decodes ~20k formulas per epoch on 2 CPU cores. The reward, exploration and
# memory settings: the `weak` group of ltl_torchrl/train/parser/config.py:WeakConfig and weak/.
method: iml

model:
  enc_hidden: 64
  dec_hidden: 128
  attn_dim: 64
  embeddings: finetune      # the machine weak release's (the open one: frozen, parser_weak_open)

optim:
  lr: 2.0e-3
  batch_size: 16            # commands per IML step (each with its `weak.memory` formulas)
  epochs: 30

run:                        # parser-iml-gen, parser-iml (model.generator=false), parser-rl-gen, ...
  name: parser-${run_tag:${..method},${..model.generator}}
  export: checkpoints/parser-${run_tag:${..method},${..model.generator}}.pt
  max_minutes: 15
