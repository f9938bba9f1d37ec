# Weak supervision (docs/spec.md §5): python -m ltl_torchrl.trainer --config-name parser_weak
#   method=iml|reinforce  model.generator=true|false  [data.dir=data/open] [key=value ...]
# Trains from (command, demonstrations) pairs and the committed planner only: the training
# file's `formula` field is never read. Everything not set here comes from parser.yaml
# (ltl_torchrl/trainer/parser_config.py:Config checks every key).
defaults:
  - parser
  - _self_

method: iml

model:                      # smaller than the supervised parser: weak supervision decodes
  enc_hidden: 64            # ~20k formulas per epoch on 2 CPU cores
  dec_hidden: 128
  attn_dim: 64
  generator: true           # J_GEN: false for the "RL" / "IML" rows
  embeddings: finetune      # the released weak parsers' (frozen: one open seed, docs/parser.md)

optim:
  lr: 2.0e-3
  batch_size: 16            # commands per IML step (each with its `weak.memory` formulas)
  epochs: 30

loss:
  gen_coeff: 0.1            # α of J_GEN

weak:                       # ltl_torchrl/trainer/parser_config.py:WeakConfig
  planner: checkpoints/planner-wide.pt  # the reward's planner of the committed weak parsers
                            #   (the paper-reward rows; checkpoints/planner.pt executes, Plan)
  reward: planner           # the demonstrator model of R(z, E): planner (the paper's) |
                            #   rational | maxent (exact, data/demonstrators.py) | accept
  demo_epsilon: 0.01        # rational / maxent: weight of off-model behaviour
  maxent_slack: 2           # maxent: steps beyond each demo's length in the episode count
  select: exec              # exported epoch: best validation exec (ties: reward) | reward
  early_factor: 1.0         # R * this when z accepts a demo before its last step (an
                            #   episode under z would stop there, docs/spec.md §2); 1: docs/spec.md §5
  size_decay: 1.0           # R(z, E) * size_decay ** (tokens of z): simplicity prior (1: off)
  samples: 16               # K formulas per command per batch (paper IML: 128)
  commands: 64              # B commands per collector batch
  epsilon: 0.15
  epsilon_final: 0.15
  budget_start: 5           # curriculum on the sampled formula length (tokens) ...
  budget_step: 3            # ... +3 ...
  budget_every: 2           # ... every 2 epochs (paper: every 10 of 50)
  gen_warmup: 0
  baseline: mean            # reinforce: leave-one-out mean | learned
  memory: 4                 # iml: pseudo-gold formulas per command
  weighting: uniform        # iml: uniform (beta = 0) | reward | best | marginal (MML)
  fit_passes: 4             # iml: passes over the memory per exploration round
  describe: 0.0             # iml: λ > 0 ranks the memory by log R + λ log p(x | z), p from a
                            #   describer fitted to the memory (docs/weak.md; 0: by R)
  lexicon: 0.0              # iml: λ > 0 ranks the memory by log R + λ log p(x | z), p from a
                            #   word-alignment lexicon fitted to the tied best formulas (0: by R)
  memory_keep: 0            # iml: accepted formulas kept per command for ranking (0: memory)
  edits: 0                  # iml: one-edit neighbours of each command's best formula that the
                            #   reward scores per epoch, ranked by its factors and the
                            #   describer (0: off)
  mine: 0                   # iml: mined formulas per command seeding the memory (0: off)
  mine_terms: 3             # iml: most temporal terms per mined formula
  named_atoms: false        # learn which atom each word names (where the demonstrations
                            #   go): mining over all of them first (unvisited sides of an "or"
                            #   included), and the parser's beam puts formulas naming them first
  wraps: []                 # iml edits: unary operators that may wrap a subformula ([F, G])

collector:                  # ltl_torchrl/collectors: single | multisync | ... (sync for RL)
  kind: single

run:
  name: parser-${run_tag:${method},${model.generator}}
  export: checkpoints/parser-${run_tag:${method},${model.generator}}.pt
  max_minutes: 15
