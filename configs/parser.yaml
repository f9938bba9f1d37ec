# Parser stage (docs/spec.md §5):
#   python -m ltl_torchrl.trainer --config-name parser [method=seq2seq] [key=value ...]
# The supervised recipe of checkpoints/parser-supervised.pt is the schema's defaults:
# ltl_torchrl/train/parser/config.py:Config (which checks every key). The groups hold what
# other recipes change: method/ (supervised | seq2seq | iml | reinforce; weak supervision:
# configs/parser_weak.yaml), weak/ (paper | rational | rational_lexicon), variant/ (machine |
# open | everyday: variant/parser/) and logger/ (wandb | online | csv | tensorboard).
defaults:
  - hydra_defaults
  - _parser                                       # the schema's defaults
  - method: supervised
  - weak: paper
  - variant: machine        # after _parser, which applies variant/parser/<variant>
  - logger: wandb
  - _self_

stage: parser
