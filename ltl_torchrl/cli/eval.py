"""``python -m ltl_torchrl.eval SUBCOMMAND ...``: evaluation entry points.

The one evaluation command (also ``ltl-eval``). Subcommands: ``parser``
(:mod:`ltl_torchrl.eval.parser`), ``planner`` and ``planner-curve``
(:mod:`ltl_torchrl.eval.planner`). Each is a library module's ``add_arguments(parser)`` (its
options) and ``main(args) -> int`` (the run, its input errors as one ``error:`` line and
status 2), listed in ``SUBCOMMANDS``; this dispatcher only builds the command line. Bad inputs
print one ``error:`` line and exit with status 2.
"""

from __future__ import annotations

import argparse
import importlib
import os
import sys

#: name -> (module, help[, add_arguments function name, main function name])
SUBCOMMANDS = {
    "planner": ("ltl_torchrl.eval.planner", "greedy success of a planner checkpoint"),
    "planner-curve": ("ltl_torchrl.eval.planner", "learning curve PNG of a planner run",
                      "add_curve_arguments", "curve_main"),
    "parser": ("ltl_torchrl.eval.parser", "Exec / Plan / Seq / Exact of a parser or baseline"),
}


def main(argv: list[str] | None = None) -> int:
    os.environ.setdefault("OMP_NUM_THREADS", "1")
    ap = argparse.ArgumentParser(prog="python -m ltl_torchrl.eval",
                                 description=__doc__.split("\n")[0])
    sub = ap.add_subparsers(dest="command", required=True, metavar="SUBCOMMAND")
    mains = {}
    for name, (module_name, help_text, *fns) in SUBCOMMANDS.items():
        add_fn, main_fn = fns or ("add_arguments", "main")
        module = importlib.import_module(module_name)
        mains[name] = getattr(module, main_fn)
        getattr(module, add_fn)(sub.add_parser(
            name, help=help_text, description=module.__doc__,
            formatter_class=argparse.RawDescriptionHelpFormatter))
    args = ap.parse_args(argv)
    try:
        return mains[args.command](args)
    except (ValueError, FileNotFoundError) as err:  # EvalError and other input errors
        print(f"error: {err}", file=sys.stderr)
        return 2
