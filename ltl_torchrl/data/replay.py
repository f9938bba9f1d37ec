"""Re-simulate demonstrations with the world functions (``envs.world``) to get their traces.

>>> from ltl_torchrl.envs.maps import Map
>>> m = Map(agent=(3, 3), facing="down", objects={"apple": (1, 3)})
>>> replay_actions(m, ["up", "use"])
[[], ['closer_apple'], ['apple', 'closer_apple']]
"""

from __future__ import annotations

from collections.abc import Sequence

import torch

from ltl_torchrl.envs import world as W
from ltl_torchrl.envs.maps import Map, maps_to_layout
from ltl_torchrl.ltl import ACTIONS, PROPOSITIONS

_ACTION_INDEX = {a: i for i, a in enumerate(ACTIONS)}


def replay_many(maps: Sequence[Map], actions: Sequence[Sequence[str]]) -> list[list[list[str]]]:
    """Traces of many demonstrations at once (one batched world per step).

    Each trace lists, for steps ``0..len(actions)``, the true propositions in ``PROPOSITIONS``
    order.
    """
    n = len(maps)
    if len(actions) != n:
        raise ValueError(f"{n} maps but {len(actions)} action sequences")
    if n == 0:
        return []
    try:
        index = [[_ACTION_INDEX[a] for a in seq] for seq in actions]
    except KeyError as e:
        raise ValueError(f"unknown action {e.args[0]!r} (known: {', '.join(ACTIONS)})") from None
    length = max(len(seq) for seq in index)
    padded = torch.tensor([seq + [0] * (length - len(seq)) for seq in index], dtype=torch.int64)
    world, obs = W.start(*maps_to_layout(maps))
    steps = [obs.propositions]
    for t in range(length):
        world, obs = W.step(world, padded[:, t])
        steps.append(obs.propositions)
    table = torch.stack(steps, 1).tolist()  # [n, length + 1, 12]
    return [
        [
            [p for p, v in zip(PROPOSITIONS, row, strict=True) if v]
            for row in table[i][: len(seq) + 1]
        ]
        for i, seq in enumerate(index)
    ]


def replay_actions(map: Map, actions: Sequence[str]) -> list[list[str]]:
    """The trace of ``actions`` from ``map``: true propositions at steps ``0..len(actions)``."""
    return replay_many([map], [actions])[0]
