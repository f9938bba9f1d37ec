# @package _global_
# method=supervised (configs/parser.yaml's): gold formulas; every setting is the schema's default
# (ltl_torchrl/train/parser/config.py:Config).
