"""``python -m ltl_torchrl.trainer``: the entry point only (the library: ltl_torchrl.train)."""
