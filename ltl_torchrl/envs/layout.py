"""Map sampling (docs/spec.md §2.5): random start layouts of the Craft world, batched and
reproducible from a ``torch.Generator``, placing objects by :func:`~.world.eligible_cells`.
"""

from __future__ import annotations

import itertools

import torch
from torch import Tensor

from ltl_torchrl.envs.world import (
    CELLS,
    EMPTY,
    N_OBJECTS,
    PLACE_PROB,
    SIZE,
    Observation,
    World,
    eligible_cells,
    start,
    tables,
)
from ltl_torchrl.ltl.symbols import FACINGS

_TRIES = 8  # candidate cells drawn at once per placement (rejection sampling)
_PERMUTATIONS = torch.tensor(list(itertools.permutations(range(N_OBJECTS))))  # [720, 6]


def sample_layout(
    n: int,
    generator: torch.Generator | None = None,
    required: Tensor | None = None,
    place_prob: float = PLACE_PROB,
    device: torch.device | str | None = None,
) -> tuple[Tensor, Tensor, Tensor]:
    """Random ``(grid [n,7,7], agent [n,2], facing [n])`` following docs/spec.md §2.

    Kinds with ``required[:, k]`` (bool ``[n, 6]``) are always placed, every other kind with
    probability ``place_prob``; at most one of each kind. Kinds are placed one at a time, in a
    uniformly random order per row, each on a uniformly drawn :func:`eligible_cells` cell (the
    rule sees the objects already placed). The robot starts on a uniform empty cell, facing a
    uniform direction. Randomness comes from ``generator`` only.

    Uniform choice among the eligible cells is done by rejection: the first eligible one of
    ``_TRIES`` uniform cells; the rare rows where none is eligible draw among the eligible cells
    directly.
    """
    if generator is not None:
        device = generator.device
    device = torch.device("cpu") if device is None else torch.device(device)
    kw = {"generator": generator, "device": device}
    include = torch.rand(n, N_OBJECTS, **kw) < place_prob
    if required is not None:
        include |= required.to(device=device, dtype=torch.bool)
    perm = torch.randint(len(_PERMUTATIONS), (n,), **kw)
    order = _PERMUTATIONS.to(device).index_select(0, perm)  # [n, 6] placement order of kinds
    include = include.gather(1, order)  # in placement order
    object_id = order + 1
    tries = torch.randint(CELLS, (n, N_OBJECTS + 1, _TRIES), **kw)  # last row: the robot
    neighbours = tables(device).neighbour.view(CELLS, len(FACINGS))
    grid = torch.zeros(n, CELLS, dtype=torch.int64, device=device)
    crowd = torch.zeros(n, CELLS + 1, dtype=torch.int64, device=device)  # occupied 4-neighbours
    for slot in range(N_OBJECTS):
        candidates = tries[:, slot]  # [n, T]
        ok = eligible_cells(grid.gather(1, candidates) != EMPTY, crowd.gather(1, candidates))
        cell, found = _first(candidates, ok)
        if not found.all():
            cell, found = _draw_masked(
                cell, found, lambda rows: eligible_cells(grid[rows] != EMPTY, crowd[rows, :CELLS]),
                generator,
            )
        place = include[:, slot : slot + 1] & found
        grid.scatter_add_(1, cell, object_id[:, slot : slot + 1] * place)  # the cell was empty
        crowd.scatter_add_(1, neighbours[cell[:, 0]], place.expand(n, len(FACINGS)).long())
    candidates = tries[:, N_OBJECTS]
    free, found = _first(candidates, grid.gather(1, candidates) == EMPTY)
    if not found.all():
        free, _ = _draw_masked(free, found, lambda rows: grid[rows] == EMPTY, generator)
    agent = tables(device).row_col.index_select(0, free[:, 0])
    facing = torch.randint(len(FACINGS), (n,), **kw)
    return grid.view(n, SIZE, SIZE), agent, facing


def _first(candidates: Tensor, ok: Tensor) -> tuple[Tensor, Tensor]:
    """The first ``ok`` candidate per row ``[n, 1]`` and whether there was one ``[n, 1]``."""
    first = ok.to(torch.uint8).argmax(1, keepdim=True)
    return candidates.gather(1, first), ok.gather(1, first)


def _draw_masked(cell: Tensor, found: Tensor, allowed, generator) -> tuple[Tensor, Tensor]:
    """Fill the rows without a cell by a uniform draw among ``allowed(rows)`` ``[m, CELLS]``."""
    rows = (~found[:, 0]).nonzero().squeeze(-1)
    mask = allowed(rows)
    priority = torch.rand(mask.shape, generator=generator, device=mask.device)
    lowest, pick = priority.masked_fill_(~mask, 2.0).min(1, keepdim=True)
    return cell.index_copy(0, rows, pick), found.index_copy(0, rows, lowest < 2.0)


def sample(
    n: int,
    generator: torch.Generator | None = None,
    required: Tensor | None = None,
    place_prob: float = PLACE_PROB,
    device: torch.device | str | None = None,
) -> tuple[World, Observation]:
    """``n`` random step-0 worlds (:func:`sample_layout`) and their observation."""
    return start(*sample_layout(n, generator, required, place_prob, device))
