# @package _global_
# variant=open: data/open, the open-lexicon split (286 words, phrasings held out); what it
# changes in each stage: variant/<stage>/open.yaml.
