"""Stored Craft maps (a start state) and their conversion to and from world tensors.

JSON format (docs/design.md)::

    {"size": 7, "agent": [row, col], "facing": "down", "objects": {"apple": [row, col], ...}}
"""

from __future__ import annotations

import json
import operator
from collections.abc import Mapping, Sequence
from dataclasses import dataclass, field

import torch
from torch import Tensor

from ltl_torchrl.envs import world as W
from ltl_torchrl.ltl.symbols import BASE_ATOMS, FACINGS

Cell = tuple[int, int]


@dataclass(frozen=True)
class Map:
    """The start state of one Craft episode: object positions, robot cell and facing.

    Every value is checked here, once: cells are pairs of integers (Python, numpy or torch;
    not bools, floats or strings, which would otherwise be truncated) on the map, ``facing``
    one of ``FACINGS``; anything else raises ``ValueError``.

    Examples:
        >>> m = Map(agent=(3, 3), facing="up", objects={"apple": (1, 3), "tree": (5, 5)})
        >>> Map.from_json(m.to_json()) == m
        True
    """

    agent: Cell
    facing: str = "down"
    objects: Mapping[str, Cell] = field(default_factory=dict)
    size: int = W.SIZE

    def __post_init__(self):
        object.__setattr__(self, "agent", _cell(self.agent, "agent"))
        if not isinstance(self.objects, Mapping):
            raise ValueError(f"objects must map names to cells, got {self.objects!r}")
        objects = {name: _cell(pos, f"objects[{name!r}]") for name, pos in self.objects.items()}
        # canonical (BASE_ATOMS) order so that equal maps print and serialise the same
        object.__setattr__(self, "objects", {a: objects[a] for a in BASE_ATOMS if a in objects})
        if self.size != W.SIZE:
            raise ValueError(f"only {W.SIZE}x{W.SIZE} maps are supported, got size {self.size}")
        if self.facing not in FACINGS:
            raise ValueError(f"facing must be one of {FACINGS}, got {self.facing!r}")
        unknown = set(objects) - set(BASE_ATOMS)
        if unknown:
            raise ValueError(f"unknown objects {sorted(unknown)}; known: {BASE_ATOMS}")
        cells = [self.agent, *objects.values()]
        if any(not (0 <= r < self.size and 0 <= c < self.size) for r, c in cells):
            raise ValueError(f"cell out of the {self.size}x{self.size} map in {self}")
        if len(set(cells)) != len(cells):
            raise ValueError(f"two things share a cell in {self}")

    def __hash__(self):
        return hash((self.agent, self.facing, tuple(self.objects.items()), self.size))

    def to_json(self) -> dict:
        """The JSON object (a ``dict``; ``json.dumps`` it to get text)."""
        return {
            "size": self.size,
            "agent": list(self.agent),
            "facing": self.facing,
            "objects": {name: list(pos) for name, pos in self.objects.items()},
        }

    @classmethod
    def from_json(cls, data: Mapping | str) -> Map:
        """Inverse of :meth:`to_json`; also accepts the JSON text. ``agent`` and ``facing`` are
        required, ``objects`` defaults to none (``ValueError`` names a missing key)."""
        if isinstance(data, str):
            data = json.loads(data)
        if not isinstance(data, Mapping):
            raise ValueError(f"a map is a JSON object, got {data!r}")
        missing = [k for k in ("agent", "facing") if k not in data]
        if missing:
            raise ValueError(f"map {dict(data)} has no {missing[0]!r}")
        return cls(
            agent=data["agent"],
            facing=data["facing"],
            objects=data.get("objects", {}),
            size=data.get("size", W.SIZE),
        )


def _cell(pos, what: str) -> Cell:
    """``pos`` as a ``(row, col)`` pair of ints; ``ValueError`` for anything but two integers."""
    try:
        if isinstance(pos, str | bytes) or len(pos) != 2:
            raise TypeError
        if any(isinstance(v, bool) for v in pos):
            raise TypeError
        r, c = (operator.index(v) for v in pos)
    except TypeError:
        raise ValueError(f"{what}: a cell is a (row, col) pair of integers, got {pos!r}") from None
    return r, c


def maps_to_layout(
    maps: Sequence[Map], device: torch.device | str | None = None
) -> tuple[Tensor, Tensor, Tensor]:
    """``(grid [n,7,7], agent [n,2], facing [n])`` int64 tensors for a list of maps."""
    n = len(maps)
    grid = torch.zeros(n, W.SIZE, W.SIZE, dtype=torch.int64)
    for i, m in enumerate(maps):
        for name, (r, c) in m.objects.items():
            grid[i, r, c] = 1 + BASE_ATOMS.index(name)
    agent = torch.tensor([m.agent for m in maps], dtype=torch.int64).reshape(n, 2)
    facing = torch.tensor([FACINGS.index(m.facing) for m in maps], dtype=torch.int64)
    return grid.to(device), agent.to(device), facing.to(device)


def layout_to_maps(grid: Tensor, agent: Tensor, facing: Tensor) -> list[Map]:
    """Inverse of :func:`maps_to_layout` (batched tensors with a leading dim).

    Raises ``ValueError`` when a grid holds two objects of one kind (not a valid map).
    """
    maps = []
    for g, a, f in zip(grid.tolist(), agent.tolist(), facing.tolist(), strict=True):
        objects: dict[str, Cell] = {}
        for r, row in enumerate(g):
            for c, obj in enumerate(row):
                if obj:
                    name = BASE_ATOMS[obj - 1]
                    if name in objects:
                        raise ValueError(f"two {name}s on the grid; not a Map")
                    objects[name] = (r, c)
        maps.append(Map(agent=tuple(a), facing=FACINGS[f], objects=objects))
    return maps
