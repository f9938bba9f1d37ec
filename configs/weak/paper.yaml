# @package _global_
# weak=paper (configs/parser.yaml's): the paper's reward, the reward planner's likelihood of the
# demonstrations (weak.planner), and IML's settings: the schema's defaults
# (ltl_torchrl/train/parser/config.py:WeakConfig).
