# @package _global_
# method=reinforce: weak supervision by REINFORCE (leave-one-out baseline), with IML's parser and
# budget (method/iml.yaml).
defaults:
  - iml@_here_
  - _self_

method: reinforce
