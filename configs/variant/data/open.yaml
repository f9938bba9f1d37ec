# The pipeline's data section with variant=open (variant/open.yaml).
variant: open
out: data/open
