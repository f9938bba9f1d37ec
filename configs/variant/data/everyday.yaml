# The pipeline's data section with variant=everyday (variant/everyday.yaml).
variant: everyday
out: data/everyday
