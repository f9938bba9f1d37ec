"""The planner-based scorer of ``R(z, E)`` (docs/spec.md §5), injected into ``envs.parse_env``.

``PlannerScorer(planner, demos)(commands, formulas)`` returns, for each (command, formula)
pair, the mean over the command's k demonstrations of the mean over steps of
``p(y_j | z, y_<j, e)`` — probabilities, i.e. ``exp`` of :func:`planner_api.score`'s
teacher-forced log-probabilities. All demonstrations of all pairs run as one planner batch
(in chunks of ``batch_rows``). Acceptance and caching are :class:`FormulaRewards`' job:

>>> from ltl_torchrl.envs import Map
>>> from ltl_torchrl.envs.parse_env import FormulaRewards
>>> from ltl_torchrl.ltl import parse
>>> from ltl_torchrl.models import CompositionalPlanner
>>> m = Map(agent=(3, 3), facing="up", objects={"apple": (2, 3)})
>>> demos = [[(m, ["use"])]]
>>> traces = [[[set(), {"apple", "closer_apple"}]]]
>>> rewards = FormulaRewards(traces, PlannerScorer(CompositionalPlanner(), demos))
>>> r = rewards([0, 0], [parse("F apple"), parse("G flag")])
>>> 0 < r[0].item() < 1, r[1].item()
(True, 0.0)
"""

from __future__ import annotations

from collections.abc import Sequence

import torch
from torch import nn

from ltl_torchrl.envs.maps import Map
from ltl_torchrl.ltl import Formula
from ltl_torchrl.models.planner_api import score


class PlannerScorer:
    """``scorer(commands, formulas) -> [N]`` planner likelihood of each command's demos.

    Args:
        planner: a planner module (``CompositionalPlanner`` or one holding it).
        demos: per command, its ``(map, actions)`` demonstrations (``data.Demo`` objects
            work too: anything with ``.map`` and ``.actions``).
        batch_rows: demonstrations per planner call.
    """

    def __init__(self, planner: nn.Module, demos: Sequence[Sequence], batch_rows: int = 1024):
        self.planner, self.batch_rows = planner, batch_rows
        self.demos = [[_pair(d) for d in ds] for ds in demos]

    def __call__(self, commands: Sequence[int], formulas: Sequence[Formula]) -> torch.Tensor:
        rows = [(i, f, m, a) for i, (c, f) in enumerate(zip(commands, formulas, strict=True))
                for m, a in self.demos[int(c)]]
        per_demo = []
        for s in range(0, len(rows), self.batch_rows):
            chunk = rows[s: s + self.batch_rows]
            logps = score(self.planner, [r[1] for r in chunk], [r[2] for r in chunk],
                          [r[3] for r in chunk])
            per_demo += [lp.exp().mean().item() if lp.numel() else 1.0 for lp in logps]
        total = torch.zeros(len(formulas))
        count = torch.zeros(len(formulas))
        for (i, *_), p in zip(rows, per_demo, strict=True):
            total[i] += p
            count[i] += 1
        return total / count.clamp(min=1)


def _pair(demo) -> tuple[Map, list[str]]:
    if hasattr(demo, "map"):
        return demo.map, list(demo.actions)
    m, actions = demo
    return (m if isinstance(m, Map) else Map.from_json(m)), list(actions)
