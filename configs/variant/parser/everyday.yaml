# The parser stages with variant=everyday (variant/everyday.yaml).
data:
  dir: data/everyday
model:
  max_len: 24               # three-step sequences reach 22 tokens
