"""Evaluation episodes of a planner: the items (formula, set name, map, demonstration), the
feasible maps they are drawn on, greedy or sampled runs (:func:`~.planner_api.rollout`, the
task env's ``env.rollout``, in batches) and the success table.

What the evaluation CLI (:mod:`ltl_torchrl.eval.planner`) and the training loop's held-out
evaluation (:mod:`ltl_torchrl.train.planner.pretrain`, through ``train.planner.utils``, which
re-exports them) share, kept in the models layer so that neither imports the other. Maps are
drawn by the docs/spec.md §2.5 rules; an item is kept only where the BFS oracle
(:mod:`ltl_torchrl.data.oracle`) finds a demonstration of at least one action, so the oracle's
success is 100% by construction and every failure is the planner's.
"""

from __future__ import annotations

import json
from collections.abc import Sequence
from dataclasses import dataclass
from pathlib import Path

import torch

from ltl_torchrl.data.belief import named_kinds
from ltl_torchrl.data.oracle import solve_batch
from ltl_torchrl.envs import world as W
from ltl_torchrl.envs.layout import sample_layout
from ltl_torchrl.envs.maps import Map, layout_to_maps
from ltl_torchrl.ltl import CLASSES, CONSTRUCTIONS, Formula, ground
from ltl_torchrl.models.planner import CompositionalPlanner
from ltl_torchrl.models.planner_api import rollout
from ltl_torchrl.models.planner_arch import PlannerConfig

__all__ = [
    "EVAL_SETS",
    "GENERAL",
    "EvalItem",
    "draw_feasible_maps",
    "run_episodes",
    "success_table",
    "uniform_policy",
    "write_items",
]

GENERAL = "general"
EVAL_SETS = (*CLASSES, *CONSTRUCTIONS, GENERAL)


# ------------------------------------------------------------------------------ items
@dataclass(frozen=True)
class EvalItem:
    """One evaluation episode: an ungrounded formula, its set name, a start map and the
    oracle's demonstration (``actions``: empty when unknown)."""

    formula: str
    cls: str
    map: Map
    actions: tuple[str, ...] = ()

    def to_json(self) -> dict:
        demo = {"map": self.map.to_json()}
        if self.actions:
            demo["actions"] = list(self.actions)
        return {"formula": self.formula, "class": self.cls, "demos": [demo]}


def draw_feasible_maps(
    formulas: Sequence[Formula],
    generator: torch.Generator,
    candidates: int = 8,
    horizon: int = W.HORIZON,
) -> list[tuple[Map, tuple[str, ...]] | None]:
    """For each (ungrounded) formula, a fresh map on which the oracle satisfies it.

    ``candidates`` maps per formula are drawn at once (objects the formula names are always
    placed); the first one with a demonstration of at least one action (not satisfied at step
    0) is kept, with the demonstration. ``None`` where no candidate is feasible.
    """
    out: list[tuple[Map, tuple[str, ...]] | None] = []
    if not formulas:
        return out
    grounded = [ground(f) for f in formulas]
    required = named_kinds(formulas)
    rows = torch.arange(len(formulas)).repeat_interleave(candidates)
    layout = sample_layout(len(rows), generator, required[rows])
    sols = solve_batch([grounded[i] for i in rows.tolist()], layout, generator, horizon)
    maps = layout_to_maps(*layout)
    for i in range(len(formulas)):
        found = None
        for j in range(i * candidates, (i + 1) * candidates):
            s = sols[j]
            if s is not None and not s.at_start:
                found = (maps[j], tuple(s.actions))
                break
        out.append(found)
    return out



def write_items(path: str | Path, items: Sequence[EvalItem]) -> None:
    """Evaluation items as JSON Lines (``formula``, ``class``, ``demos: [{map, actions}]``)."""
    with open(path, "w", encoding="utf-8") as fh:
        for it in items:
            fh.write(json.dumps(it.to_json(), sort_keys=True) + "\n")



# ------------------------------------------------------------------------------ evaluation
def uniform_policy(planner: PlannerConfig) -> CompositionalPlanner:
    """A planner whose action distribution is uniform (zero actor head): the random policy."""
    net = CompositionalPlanner(planner)
    with torch.no_grad():
        net.actor.weight.zero_()
        net.actor.bias.zero_()
    return net


def run_episodes(
    net: CompositionalPlanner,
    items: Sequence[EvalItem],
    greedy: bool = True,
    seed: int = 0,
    horizon: int = W.HORIZON,
    chunk: int = 512,
) -> tuple[list[bool], list[int]]:
    """Success and episode length (actions taken) of ``net`` on every item, in batches."""
    gen = torch.Generator(device=net.device).manual_seed(seed)
    success: list[bool] = []
    lengths: list[int] = []
    was_training = net.training
    net.eval()
    for lo in range(0, len(items), chunk):
        part = items[lo: lo + chunk]
        out = rollout(net, [it.formula for it in part], [it.map for it in part], greedy=greedy,
                      horizon=horizon, grounded=False, generator=gen)
        success += out["success"].tolist()
        lengths += [len(a) for a in out["actions"]]
    net.train(was_training)
    return success, lengths


def success_table(items: Sequence[EvalItem], success: Sequence[bool]) -> dict[str, float]:
    """``{set name: success rate}`` plus ``classes`` (all class items) and ``all``."""
    table: dict[str, float] = {}
    groups: dict[str, list[bool]] = {}
    for it, ok in zip(items, success, strict=True):
        groups.setdefault(it.cls, []).append(bool(ok))
    for name in sorted(groups, key=lambda n: (EVAL_SETS + (n,)).index(n)):
        table[name] = sum(groups[name]) / len(groups[name])
    in_classes = [ok for it, ok in zip(items, success, strict=True) if it.cls in CLASSES]
    if in_classes:
        table["classes"] = sum(in_classes) / len(in_classes)
    if success:
        table["all"] = sum(map(bool, success)) / len(success)
    return table
