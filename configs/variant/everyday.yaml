# @package _global_
# variant=everyday: data/everyday, everyday phrasing (sequencing and until common, test words
# unseen); what it changes in each stage: variant/<stage>/everyday.yaml.
