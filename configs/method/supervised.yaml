# @package _global_
# method=supervised (configs/parser.yaml's): gold formulas; every setting is the schema's default
# (ltl_torchrl/trainer/parser_config.py:Config).
