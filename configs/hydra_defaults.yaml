# Hydra's own outputs off: every stage writes into its run directory (run.root/run.name).
hydra:
  run:
    dir: .
  output_subdir: null
  job:
    chdir: false
