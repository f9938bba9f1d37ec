"""``python -m ltl_torchrl.eval SUBCOMMAND ...``: evaluation entry points.

Subcommands: ``planner`` (:mod:`ltl_torchrl.eval.planner`). A ``parser`` subcommand plugs in the
same way: a module with ``add_arguments(parser)`` and ``main(args) -> int`` listed in
``SUBCOMMANDS``. Bad inputs print one ``error:`` line and exit with status 2.
"""

from __future__ import annotations

import argparse
import importlib
import os
import sys

SUBCOMMANDS = {
    "planner": ("ltl_torchrl.eval.planner", "greedy success of a planner checkpoint"),
    "parser": ("ltl_torchrl.eval.parser", "Exec / Plan / Seq / Exact of a parser or baseline"),
}


def main(argv: list[str] | None = None) -> int:
    os.environ.setdefault("OMP_NUM_THREADS", "1")
    ap = argparse.ArgumentParser(prog="python -m ltl_torchrl.eval", description=__doc__.split("\n")[0])
    sub = ap.add_subparsers(dest="command", required=True, metavar="SUBCOMMAND")
    modules = {}
    for name, (module_name, help_text) in SUBCOMMANDS.items():
        module = importlib.import_module(module_name)
        modules[name] = module
        module.add_arguments(sub.add_parser(name, help=help_text, description=module.__doc__,
                                            formatter_class=argparse.RawDescriptionHelpFormatter))
    args = ap.parse_args(argv)
    module = modules[args.command]
    try:
        return module.main(args)
    except (ValueError, FileNotFoundError) as err:  # EvalError and other input errors
        print(f"error: {err}", file=sys.stderr)
        return 2


if __name__ == "__main__":
    sys.exit(main())
