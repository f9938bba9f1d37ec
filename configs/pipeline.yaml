# The main job (`make run`, `python -m ltl_torchrl.trainer`): data -> parser -> eval -> report.
# Each section is checked against its schema (ltl_torchrl/cli/pipeline.py), composed from the
# schema defaults (_data, _parser, _eval, _report) and, for the parser, the groups of
# configs/parser_weak_rational.yaml (the recipe of checkpoints/parser-weak.pt); the wiring is
# interpolated below. Override e.g. variant=open, parser.optim.epochs=10,
# method@parser=reinforce, weak@parser=rational.
defaults:
  - hydra_defaults
  - _pipeline
  - _data@data                                    # ltl_torchrl/cli/pipeline.py: DataConfig
  - _parser@parser                                # ltl_torchrl/train/parser/config.py: Config
  - method@parser: iml
  - weak@parser: rational_lexicon
  - _eval@eval                                    # ltl_torchrl/cli/pipeline.py: EvalConfig
  - _report@report                                # ltl_torchrl/cli/pipeline.py: ReportConfig
  - variant: machine                              # after the _<stage> nodes, which read it
  - _self_

stage: pipeline                 # eval.json, eval.md, report.md and PNGs go to <root>/<name>/

parser:
  data:
    dir: ${data.out}                              # trains on what the data step wrote
  weak:
    planner: ${eval.planner}    # one planner (read by the reward only with weak.reward=planner)
  run:
    name: ${name}-parser                          # runs/pipeline-parser: resumable + logs
    export: ${root}/${name}/parser-weak.pt        # checkpoints/ keeps the released models
  # skip_if_checkpoint (true: reuse run.export when it exists): the pipeline schema's false

eval:
  checkpoint: ${parser.run.export}
  split: ${data.out}/test.jsonl
  run:
    root: ${root}
    name: ${name}

report:
  parser_run: ${parser.run.root}/${parser.run.name}
  run: ${eval.run}
