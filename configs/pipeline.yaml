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

parser:                 # ltl_torchrl/trainer/parser.py: Config (+ skip_if_checkpoint)
  method: supervised    # weak supervision (reinforce | iml) lands later
  # 40 supervised epochs take 15-30 min on a busy 2-core machine (over the 20-min budget), so
  # by default the committed checkpoints/parser-<method>.pt is reused; set false to train it
  # (resumes runs/parser-<method>), e.g. parser.skip_if_checkpoint=false parser.optim.epochs=15
  skip_if_checkpoint: true   # run.name / run.export default to parser-<method>(.pt)

eval:                   # ltl_torchrl/eval/stage.py: Config
  planner: checkpoints/planner.pt   # Plan is skipped (noted) when missing
  decode: beam
  beam: 10

report:                 # ltl_torchrl/eval/report.py: Config
  tracks: 3
