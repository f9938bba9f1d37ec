"""``python -m ltl_torchrl.eval``: the entry shim of :mod:`ltl_torchrl.cli.eval`."""
import sys

from ltl_torchrl.cli.eval import SUBCOMMANDS, main  # noqa: F401

if __name__ == "__main__":
    sys.exit(main())
