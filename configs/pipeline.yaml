# The main job (`make run`, `python -m ltl_torchrl.trainer`): data -> parser -> eval -> report.
# Each group is the config of that stage (checked against its schema); unset wiring is filled
# in by ltl_torchrl/trainer/pipeline.py (parser trains on data.out, eval scores parser.run.export
# on data.out/test.jsonl into runs/<name>, report reads it). Override e.g. parser.optim.epochs=10.
defaults:
  - hydra_defaults
  - _self_

stage: pipeline
name: pipeline          # eval.json, eval.md, report.md and PNGs go to runs/pipeline/
root: runs

data:                   # ltl_torchrl/trainer/data.py: Config
  out: data/machine
  variant: machine
  seed: 0

parser:                 # ltl_torchrl/trainer/parser_config.py: Config (+ skip_if_checkpoint)
  method: iml           # the recipe of checkpoints/parser-weak.pt (configs/parser_weak_rational.yaml)
  model: {enc_hidden: 64, dec_hidden: 128, attn_dim: 64, generator: true, embeddings: finetune}
  optim: {lr: 2.0e-3, batch_size: 16, epochs: 30}
  weak: {planner: checkpoints/planner.pt, reward: rational, early_factor: 0.01, mine: 16,
         named_atoms: true, memory_keep: 8, lexicon: 1.0, weighting: best, select: reward}
  run:
    name: pipeline-parser       # runs/pipeline-parser: resumable checkpoint + logs
    export: runs/pipeline/parser-weak.pt   # checkpoints/ keeps the released models
    max_minutes: 11             # + setup, data, eval, report: within 20 minutes on 2 cores
  skip_if_checkpoint: false     # true: reuse run.export when it exists

eval:                   # ltl_torchrl/eval/stage.py: Config
  planner: checkpoints/planner.pt   # Plan is skipped (noted) when missing
  decode: beam
  beam: 10

report:                 # ltl_torchrl/eval/report.py: Config
  tracks: 3
