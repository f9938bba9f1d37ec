"""``python -m ltl_torchrl.parse``: the entry shim of :mod:`ltl_torchrl.cli.parse`."""
import sys

from ltl_torchrl.cli.parse import main

if __name__ == "__main__":
    sys.exit(main())
