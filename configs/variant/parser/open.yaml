# The parser stages with variant=open (variant/open.yaml).
data:
  dir: data/open
