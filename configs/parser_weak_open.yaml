# The released open-lexicon weak parser checkpoints/parser-weak-open.pt (docs/weak.md "Recipe"):
#   python -m ltl_torchrl.trainer --config-name parser_weak_open [seed=S]    # ~15 min on 2 cores
# The machine release's reward, names and mined memory (weak/rational.yaml; the lexicon and
# recombination add no Exact on this split) on data/open, with every word read by its frozen
# GloVe vector, so that a word training never saw reads as its neighbour (docs/parser.md
# "Words never seen in training"); 6 epochs, the exported one chosen by validation reward.
# The export stays in runs/: releasing is a copy.
defaults:
  - parser_weak_rational
  - override weak: rational
  - override variant: open
  - _self_

model:
  embeddings: frozen        # method/iml.yaml's finetune reads unseen words as unknown

optim:
  epochs: 6

run:
  name: parser-weak-open
  max_minutes: 60           # a guard; the epochs set the length
