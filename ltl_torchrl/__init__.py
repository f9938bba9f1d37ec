"""ltl_torchrl: grounded semantic parsing into LTL_f on TorchRL.

The five-minute library is :mod:`ltl_torchrl.api`, re-exported here and imported on first use
(so that ``import ltl_torchrl`` and the command lines' ``--help`` stay fast)::

    from ltl_torchrl import Parser, Planner, random_map
    result = Parser.load("supervised").parse("eventually take the apple")
    run = Planner.load().execute(result, random_map(result.formula, seed=0))
"""

from __future__ import annotations

from typing import TYPE_CHECKING, Any

if TYPE_CHECKING:
    from ltl_torchrl.api import Execution, Parser, ParseResult, Planner, random_map

__all__ = ["Execution", "ParseResult", "Parser", "Planner", "random_map"]


def __getattr__(name: str) -> Any:
    if name in __all__:
        from ltl_torchrl import api

        return getattr(api, name)
    raise AttributeError(f"module 'ltl_torchrl' has no attribute {name!r}")
