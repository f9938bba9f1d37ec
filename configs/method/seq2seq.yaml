# @package _global_
# method=seq2seq: the end-to-end baseline (sentence -> actions; its sizes: the `seq2seq` group of
# ltl_torchrl/train/parser/config.py:Config).
method: seq2seq
run:
  name: parser-seq2seq
  export: checkpoints/parser-seq2seq.pt
