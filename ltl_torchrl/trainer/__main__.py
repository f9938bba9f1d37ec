"""``python -m ltl_torchrl.trainer``: the entry shim of :mod:`ltl_torchrl.cli.app`."""
from ltl_torchrl.cli.app import STAGES, USER_ERRORS, cli, main, run_stage  # noqa: F401

if __name__ == "__main__":
    cli()
