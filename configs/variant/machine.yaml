# @package _global_
# variant=machine: data/machine, the generated machine phrasings (every stage's defaults).
# What a variant changes in a stage is variant/<stage>/<variant>.yaml (none here).
