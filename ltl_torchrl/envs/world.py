"""The Craft world of docs/spec.md §2 as batched torch functions.

Every rule of the world is written once, here, as a function over a batch of ``n`` worlds
(leading dimension; no Python loop over rows). The TorchRL env (:mod:`.craft`), the task layer
(:mod:`.task`) and the Gymnasium env (:mod:`.gym`) all call these functions.

The rules, one function each:

- :func:`blocks` — what stops a move: every object, and the edge of the map.
- :func:`pickable` — what ``use`` picks up: items (apple, orange, pear); landmarks stay.
- :func:`object_distances` — Manhattan distance to each kind of object (0 when the item is
  held, ``width + height`` when the kind is absent).
- :func:`closer_rule` — the three ``closer_x`` cases.
- :func:`adjacent_landmarks` — a landmark atom holds while that landmark is in one of the 8
  cells around the robot (diagonals count).
- :func:`eligible_cells` — map sampling: an empty cell with at most 2 occupied 4-neighbours.

Map sampling is in :mod:`.layout`, the robot's memory of the cells it has seen in
:mod:`.memory`, the action names and their checks in :mod:`.actions`.

Cells are addressed by flat index ``row * SIZE + col``. Index ``CELLS`` (49) is an "off-map"
sentinel cell whose content is :data:`OFF_MAP`, so bounds checks are table look-ups; an object
kind that is not on the grid has position :data:`NOWHERE` (50). A map holds at most one object
of each kind (docs/spec.md §2), so "the nearest x" is "the x".

Examples:
    >>> import torch
    >>> from ltl_torchrl.envs import layout, world
    >>> w, obs = layout.sample(3, torch.Generator().manual_seed(0))
    >>> w, obs = world.step(w, torch.tensor([0, 1, 4]))  # down, up, use
    >>> obs.window.shape, obs.propositions.shape
    (torch.Size([3, 8, 5, 5]), torch.Size([3, 12]))
"""

from __future__ import annotations

from typing import NamedTuple

import torch
from torch import Tensor

from ltl_torchrl.ltl.symbols import ACTIONS, BASE_ATOMS, FACINGS, ITEMS, LANDMARKS

SIZE = 7  # the map is SIZE x SIZE
CELLS = SIZE * SIZE
VIEW = 5  # side of the egocentric window
PAD = VIEW // 2  # off-map rows/columns a window can show beyond each edge
FRAME = SIZE + 2 * PAD  # 11: side of the padded frame, every cell some window can show
MEMORY = 2 * SIZE - 1  # 13: side of the egocentric memory, the whole map from any cell
HORIZON = 20  # steps per episode
PLACE_PROB = 0.3  # probability of placing an object the command does not name
MAX_OCCUPIED_NEIGHBOURS = 2  # a cell may receive an object only if <= 2 4-neighbours occupied
# closer_x at step 0: true for every kind on the map or held (docs/spec.md §2 says false), so that
# `closer_p U p` can hold at the start and safety formulas are feasible (docs/design.md).
CLOSER_AT_START = True

N_OBJECTS = len(BASE_ATOMS)  # 6 kinds; object id = 1 + BASE_ATOMS.index(name)
N_ITEMS = len(ITEMS)  # item ids are 1..3 (ITEMS lead BASE_ATOMS), landmark ids 4..6
EMPTY = 0
OFF_MAP = N_OBJECTS + 1  # 7: content of the off-map cell; window channel 7
N_CHANNELS = OFF_MAP + 1  # 8 window channels: empty, 6 objects, off-map
NOWHERE = CELLS + 1  # position of a kind that is not on the grid
ABSENT_DISTANCE = 2 * SIZE  # width + height: distance to a kind that is nowhere
N_PROPOSITIONS = 2 * N_OBJECTS  # base atoms, then closer_* (PROPOSITIONS order)
USE = ACTIONS.index("use")  # actions 0..3 are moves; a move sets facing = action
MOVES = {"down": (1, 0), "up": (-1, 0), "left": (0, -1), "right": (0, 1)}  # (drow, dcol)

assert ITEMS == BASE_ATOMS[:N_ITEMS] and LANDMARKS == BASE_ATOMS[N_ITEMS:]
assert FACINGS == ACTIONS[:USE] and tuple(MOVES) == FACINGS


class World(NamedTuple):
    """A batch of ``n`` Craft worlds (all int64 unless stated)."""

    grid: Tensor  # [n, 7, 7] object ids (0 empty)
    agent: Tensor  # [n, 2] (row, col)
    facing: Tensor  # [n] index into FACINGS
    inventory: Tensor  # [n, 3] count held per item, ITEMS order
    distance: Tensor  # [n, 6] object_distances at the last step (for closer_*)
    closer: Tensor  # [n, 6] bool, closer_* at the last step
    steps: Tensor  # [n] steps taken since the start


class Observation(NamedTuple):
    """What the agent observes of a :class:`World` batch."""

    window: Tensor  # [n, 8, 5, 5] float one-hot: 0 empty, 1..6 objects, 7 off-map
    inventory: Tensor  # [n, 3] float
    facing: Tensor  # [n, 4] float one-hot
    propositions: Tensor  # [n, 12] bool, PROPOSITIONS order


class Tables(NamedTuple):
    """Index tables of the map geometry (:func:`tables`), so that the rules are look-ups."""

    neighbour: Tensor  # [CELLS * 4] flat: cell one step from `cell` towards `facing`, or CELLS
    row_col: Tensor  # [CELLS, 2]
    distance: Tensor  # [CELLS * (CELLS + 2)] flat: Manhattan distance cell -> position
    adjacent: Tensor  # [CELLS * (CELLS + 2)] flat bool: position is one of the 8 around cell
    window: Tensor  # [CELLS, 25] the window's cells around each cell, CELLS where off-map
    cell_ids: Tensor  # [CELLS] = 0..48
    facing_one_hot: Tensor  # [4, 4] float
    one: Tensor  # [1, 1, 1] float 1 (scatter with an expanded source beats a scalar value)
    off_map: Tensor  # [1, 1] = OFF_MAP
    pickable: Tensor  # [N_CHANNELS] bool, by content id: the items
    item_one_hot: Tensor  # [N_CHANNELS, 3] int64, by content id: one-hot of the item, else 0


_TABLES: dict[torch.device, Tables] = {}


def flat_index(r: Tensor, c: Tensor) -> Tensor:
    """Flat cell ``r * SIZE + c`` of (row, col) tensors; ``CELLS`` (off-map) outside the map."""
    inside = (r >= 0) & (r < SIZE) & (c >= 0) & (c < SIZE)
    return torch.where(inside, r * SIZE + c, CELLS)


def window_offsets() -> Tensor:
    """``[VIEW ** 2, 2]`` (drow, dcol) of the window's cells around the robot, row-major."""
    span = range(-PAD, PAD + 1)
    return torch.tensor([(dr, dc) for dr in span for dc in span])


def tables(device: torch.device) -> Tables:
    """The :class:`Tables` on ``device`` (built once per device, then cached)."""
    cached = _TABLES.get(device)
    if cached is None:
        rows = torch.arange(SIZE).repeat_interleave(SIZE)  # [CELLS]
        cols = torch.arange(SIZE).repeat(SIZE)
        moves = torch.tensor(list(MOVES.values()))  # [4, 2]
        items = (torch.arange(N_CHANNELS) >= 1) & (torch.arange(N_CHANNELS) <= N_ITEMS)
        offsets = window_offsets()  # [25, 2]
        dr = (rows[:, None] - rows).abs()  # [CELLS, CELLS]
        dc = (cols[:, None] - cols).abs()
        distance = torch.full((CELLS, CELLS + 2), ABSENT_DISTANCE)
        distance[:, :CELLS] = dr + dc
        adjacent = torch.zeros(CELLS, CELLS + 2, dtype=torch.bool)
        adjacent[:, :CELLS] = (torch.maximum(dr, dc) == 1)
        cached = Tables(
            neighbour=flat_index(rows[:, None] + moves[:, 0], cols[:, None] + moves[:, 1]).view(-1),
            row_col=torch.stack([rows, cols], 1),
            distance=distance.view(-1),
            adjacent=adjacent.view(-1),
            window=flat_index(rows[:, None] + offsets[:, 0], cols[:, None] + offsets[:, 1]),
            cell_ids=torch.arange(CELLS),
            facing_one_hot=torch.eye(len(FACINGS)),
            one=torch.ones(1, 1, 1),
            off_map=torch.full((1, 1), OFF_MAP),
            pickable=items,
            item_one_hot=torch.eye(N_CHANNELS, dtype=torch.int64)[:, 1 : N_ITEMS + 1],
        )
        cached = Tables(*(t.to(device) for t in cached))
        _TABLES[device] = cached
    return cached

# --------------------------------------------------------------------------------------------
# The rules, one function each.


def blocks(content: Tensor) -> Tensor:
    """A move into a cell with this content fails: every object blocks, so does the map edge."""
    return content != EMPTY


def pickable(content: Tensor) -> Tensor:
    """``use`` on a cell with this content picks it up: items (ids ``1..N_ITEMS``) only, never
    landmarks (a table look-up by id)."""
    return tables(content.device).pickable.index_select(0, content)


def object_distances(here: Tensor, positions: Tensor, inventory: Tensor) -> Tensor:
    """Manhattan distance from the robot (flat cell ``here [n]``) to each kind; ``[n, 6]``.

    A held item is at distance 0; a kind that is nowhere at ``ABSENT_DISTANCE``.
    """
    distance = _lookup(tables(here.device).distance, here, positions)
    distance[:, :N_ITEMS].masked_fill_(inventory > 0, 0)
    return distance


def closer_rule(
    distance: Tensor,
    prev_distance: Tensor,
    prev_closer: Tensor,
    inventory_changed: Tensor,
    facing_kind: Tensor,
) -> Tensor:
    """``closer_x`` at a step ``t > 0`` (docs/spec.md §2.4); all ``[n, 6]`` but
    ``inventory_changed [n]``.

    True when the distance to ``x`` went down; or it is unchanged, the inventory changed and
    ``closer_x`` held at ``t - 1``; or it is unchanged and the robot now faces ``x``
    (``facing_kind[:, k]``: the faced cell holds kind ``k``). At step 0 it is
    :data:`CLOSER_AT_START` for the kinds present (:func:`start`).
    """
    unchanged = distance == prev_distance
    return (distance < prev_distance) | (
        unchanged & ((inventory_changed[:, None] & prev_closer) | facing_kind)
    )


def adjacent_landmarks(here: Tensor, positions: Tensor) -> Tensor:
    """Landmark atoms ``[n, 3]``: the landmark is in one of the 8 cells around the robot."""
    return _lookup(tables(here.device).adjacent, here, positions[:, N_ITEMS:])


def eligible_cells(occupied: Tensor, occupied_neighbours: Tensor) -> Tensor:
    """Cells that may receive an object during map sampling: empty, with at most
    ``MAX_OCCUPIED_NEIGHBOURS`` of their 4-neighbours occupied."""
    return ~occupied & (occupied_neighbours <= MAX_OCCUPIED_NEIGHBOURS)


# --------------------------------------------------------------------------------------------
# Helpers built on the rules.


def _lookup(table: Tensor, here: Tensor, positions: Tensor) -> Tensor:
    """``table[here, positions]`` for a flat ``[CELLS * (CELLS + 2)]`` table."""
    index = here[:, None] * (CELLS + 2) + positions
    return table.index_select(0, index.view(-1)).view(index.shape)


def with_off_map(grid: Tensor) -> Tensor:
    """Flat grid ``[n, CELLS + 1]`` whose last cell is the off-map sentinel."""
    n = grid.shape[0]
    off_map = tables(grid.device).off_map.expand(n, 1)
    return torch.cat([grid.reshape(n, CELLS), off_map], 1)


def flat_cell(agent: Tensor) -> Tensor:
    """``[n, 2]`` (row, col) to flat cell index ``[n]``."""
    return agent[:, 0] * SIZE + agent[:, 1]


def object_positions(cells: Tensor) -> Tensor:
    """Flat cell of each kind ``[n, 6]`` (``NOWHERE`` if not on the grid), from at most one
    object per kind."""
    n = cells.shape[0]
    t = tables(cells.device)
    positions = cells.new_full((n, N_CHANNELS), NOWHERE)
    positions.scatter_(1, cells[:, :CELLS], t.cell_ids.expand(n, CELLS))
    return positions[:, 1 : N_OBJECTS + 1]


def faced_cell(here: Tensor, facing: Tensor) -> Tensor:
    """The flat cell the robot faces ``[n]`` (``CELLS`` when off the map)."""
    return tables(here.device).neighbour.index_select(0, here * len(FACINGS) + facing)


def window_cells(agent: Tensor) -> Tensor:
    """Bool ``[n, CELLS]``: the cells inside the window of a robot at ``agent [n, 2]``."""
    cells = tables(agent.device).window.index_select(0, flat_cell(agent))  # [n, 25]
    inside = torch.zeros(len(agent), CELLS + 1, dtype=torch.bool, device=agent.device)
    return inside.scatter_(1, cells, True)[:, :CELLS]


def neighbour_counts(occupied: Tensor) -> Tensor:
    """``[n, CELLS]``: how many of each cell's 4-neighbours are ``occupied [n, CELLS]``."""
    neighbours = tables(occupied.device).neighbour.view(CELLS, len(FACINGS))
    padded = torch.cat([occupied, torch.zeros_like(occupied[:, :1])], 1)  # off-map: empty
    return padded[:, neighbours].sum(-1)


def observe(world: World) -> Observation:
    """The agent's observation of each world: window, inventory, facing, propositions."""
    cells = with_off_map(world.grid)
    return _observe(world, cells, flat_cell(world.agent), object_positions(cells))


def _observe(world: World, cells: Tensor, here: Tensor, positions: Tensor) -> Observation:
    t = tables(cells.device)
    n = cells.shape[0]
    window_ids = cells.gather(1, t.window.index_select(0, here))  # [n, 25]
    window = torch.zeros(n, N_CHANNELS, VIEW * VIEW, device=cells.device)
    window.scatter_(1, window_ids[:, None, :], t.one.expand(n, 1, VIEW * VIEW))
    return Observation(
        window=window.view(n, N_CHANNELS, VIEW, VIEW),
        inventory=world.inventory.to(torch.float32),
        facing=t.facing_one_hot.index_select(0, world.facing),
        propositions=_propositions(world, here, positions),
    )


def _propositions(world: World, here: Tensor, positions: Tensor) -> Tensor:
    """``[n, 12]`` bool in PROPOSITIONS order: items held, landmarks adjacent, closer_*."""
    return torch.cat([world.inventory > 0, adjacent_landmarks(here, positions), world.closer], 1)


def start(
    grid: Tensor, agent: Tensor, facing: Tensor, inventory: Tensor | None = None
) -> tuple[World, Observation]:
    """The step-0 worlds for given layouts (``closer_*`` = CLOSER_AT_START, distances measured).

    Raises ``ValueError`` if a grid holds an unknown id or two objects of one kind, or if the
    robot stands on an object.
    """
    n = grid.shape[0]
    device = grid.device
    if inventory is None:
        inventory = torch.zeros(n, N_ITEMS, dtype=torch.int64, device=device)
    if ((grid < EMPTY) | (grid > N_OBJECTS)).any():
        raise ValueError(f"grid cells hold object ids 0..{N_OBJECTS}")
    cells = with_off_map(grid)
    positions = object_positions(cells)
    objects = (cells[:, :CELLS] != EMPTY).sum(1)
    if (objects != (positions != NOWHERE).sum(1)).any():
        raise ValueError("a Craft map holds at most one object of each kind")
    here = flat_cell(agent)
    if (cells.gather(1, here[:, None]) != EMPTY).any():
        raise ValueError("the robot must start on an empty cell")
    distance = object_distances(here, positions, inventory)
    world = World(
        grid=grid.reshape(n, SIZE, SIZE),
        agent=agent,
        facing=facing,
        inventory=inventory,
        distance=distance,
        closer=(distance < ABSENT_DISTANCE) & CLOSER_AT_START,
        steps=torch.zeros(n, dtype=torch.int64, device=device),
    )
    return world, _observe(world, cells, here, positions)


def step(world: World, action: Tensor) -> tuple[World, Observation]:
    """Apply ``action [n]`` (int64 index into ACTIONS) to every world of the batch.

    A move sets the facing and moves the robot unless the target cell :func:`blocks`;
    ``use`` moves a :func:`pickable` object from the faced cell into the inventory.
    Returns the next worlds and their observation.
    """
    world, cells, here, positions = _advance(world, action)
    return world, _observe(world, cells, here, positions)


def step_propositions(world: World, action: Tensor) -> tuple[World, Tensor]:
    """:func:`step` without the window: the next worlds and their ``propositions [n, 12]``
    (what a search over the world needs; about half the cost)."""
    world, _, here, positions = _advance(world, action)
    return world, _propositions(world, here, positions)


def _advance(world: World, action: Tensor) -> tuple[World, Tensor, Tensor, Tensor]:
    """The rules of :func:`step`: the next worlds, their padded cells, robot cells and object
    positions."""
    t = tables(action.device)
    n = action.shape[0]
    is_move = action < USE
    facing = torch.where(is_move, action, world.facing)
    here = flat_cell(world.agent)
    target = faced_cell(here, facing)  # [n]; the move's target, or the cell `use` acts on
    cells = with_off_map(world.grid)
    content = cells.gather(1, target[:, None])[:, 0]
    moved = is_move & blocks(content).logical_not_()
    picked = pickable(content).logical_and_(~is_move)

    here = torch.where(moved, target, here)
    cells = cells.scatter(1, target[:, None], content.masked_fill(picked, EMPTY)[:, None])
    gained = t.item_one_hot.index_select(0, content) * picked[:, None]  # [n, 3]
    inventory = world.inventory + gained

    positions = object_positions(cells)
    distance = object_distances(here, positions, inventory)
    facing_kind = positions == faced_cell(here, facing)[:, None]
    closer = closer_rule(distance, world.distance, world.closer, picked, facing_kind)
    world = World(
        grid=cells[:, :CELLS].view(n, SIZE, SIZE),
        agent=t.row_col.index_select(0, here),
        facing=facing,
        inventory=inventory,
        distance=distance,
        closer=closer,
        steps=world.steps + 1,
    )
    return world, cells, here, positions
