"""``python -m ltl_torchrl.collectors``: the entry shim of :mod:`ltl_torchrl.cli.collectors`."""
from ltl_torchrl.cli.collectors import main

if __name__ == "__main__":
    main()
