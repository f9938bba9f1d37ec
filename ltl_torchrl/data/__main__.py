"""``python -m ltl_torchrl.data``: the entry shim of :mod:`ltl_torchrl.cli.data`."""
import sys

from ltl_torchrl.cli.data import main

if __name__ == "__main__":
    sys.exit(main())
