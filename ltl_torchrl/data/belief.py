"""A window-limited expert: the oracle's advice averaged over the maps the robot cannot rule out.

The oracle (:mod:`.oracle`) sees the whole 7×7 map; the planner sees its 5×5 window
(docs/spec.md §2.6). This expert knows what the planner could know: the cells that have been in
the window so far, but not where on the map it stands (away from the edges every window looks
alike). At each step it draws ``m`` maps that agree with every window seen, each with the robot
at a position those windows allow (the kinds not yet seen are re-placed by the docs/spec.md
§2.5 rules on unseen cells: named kinds always, others with the placement probability),
replays the actions taken so far on each, and asks the oracle for the shortest continuations
from there. Samples on which the episode would already have ended vote for nothing; every other
sample votes for each action that begins one of its shortest continuations, and the expert
takes the most voted action (ties at random).

It is a QMDP-style approximation of the best window-limited policy (it does not plan to look),
used to measure how much the window costs and as a teacher whose choices depend only on what
the student can see. Two simplifications of the exact posterior: unnamed kinds not seen so far
are placed with the prior probability (the posterior one is a little lower; they only change
obstacles), and the positions the windows allow are taken as equally likely.
"""

from __future__ import annotations

from collections.abc import Sequence

import torch
from torch import Tensor

from ltl_torchrl.data.oracle import N_ACTIONS, shortest_continuations
from ltl_torchrl.data.product import TransitionCache, letter_codes
from ltl_torchrl.envs import world as W
from ltl_torchrl.envs.craft import CraftEnv
from ltl_torchrl.ltl import BASE_ATOMS, Formula, ground, parse


def named_kinds(formulas: Sequence[Formula]) -> Tensor:
    """Bool ``[n, 6]``: the object kinds each formula names (grounded or not)."""
    return CraftEnv.required_mask([[a for a in BASE_ATOMS if a in f.atoms()] for f in formulas])


def consistent_layouts(grid: Tensor, seen: Tensor, required: Tensor, m: int,
                       generator: torch.Generator | None = None,
                       place_prob: float = W.PLACE_PROB) -> Tensor:
    """``m`` start grids per row ``[n * m, 7, 7]`` (row-major: row ``i``'s at ``i*m..``) that
    equal ``grid [n, 7, 7]`` on the ``seen [n, 49]`` cells.

    A kind whose cell in ``grid`` is seen stays there; every other kind is placed, in a random
    order, on a uniformly drawn unseen cell that :func:`~ltl_torchrl.envs.world.eligible_cells`
    allows, always if ``required [n, 6]`` names it, else with probability ``place_prob``.
    """
    n = grid.shape[0]
    flat = grid.reshape(n, W.CELLS).repeat_interleave(m, 0)
    seen = seen.repeat_interleave(m, 0)
    required = required.repeat_interleave(m, 0).bool()
    rows = n * m
    kw = {"generator": generator, "device": grid.device}
    out = torch.where(seen, flat, torch.zeros_like(flat))
    kinds = torch.arange(1, W.N_OBJECTS + 1, device=grid.device)
    kept = (out.unsqueeze(-1) == kinds).any(1)  # [rows, 6] kinds already fixed by a seen cell
    include = (required | (torch.rand(rows, W.N_OBJECTS, **kw) < place_prob)) & ~kept
    order = torch.rand(rows, W.N_OBJECTS, **kw).argsort(1)
    for slot in range(W.N_OBJECTS):
        kind = order[:, slot]
        occupied = out != W.EMPTY
        allowed = W.eligible_cells(occupied, W.neighbour_counts(occupied.long())) & ~seen
        priority = torch.rand(rows, W.CELLS, **kw).masked_fill_(~allowed, 2.0)
        lowest, cell = priority.min(1)
        place = include.gather(1, kind[:, None])[:, 0] & (lowest < 2.0)
        current = out.gather(1, cell[:, None])[:, 0]
        out.scatter_(1, cell[:, None], torch.where(place, kind + 1, current)[:, None])
    return out.view(rows, W.SIZE, W.SIZE)


def frame_shifts(low: Tensor, high: Tensor, generator: torch.Generator | None = None) -> Tensor:
    """A random shift ``[k, 2]`` of the robot's frame that no window seen so far rules out.

    The robot does not know where it is: a window shows the edge of the map only from rows (or
    columns) 0, 1, 5 and 6, and any of 2, 3, 4 looks the same. So while every row it has stood
    on (``low..high [k, 2]``, per axis) is in 2..4, the map may be shifted by any ``d`` that
    keeps them there; once it has been on another row, the shift is 0. Uniform over those
    shifts (the start cell is uniform over the empty cells).
    """
    middle = (low >= 2) & (high <= 4)
    lo = torch.where(middle, 2 - low, 0)
    span = torch.where(middle, 4 - high, 0) - lo + 1
    u = torch.rand(low.shape, generator=generator, device=low.device)
    return lo + (u * span).long()


def shift_cells(cells: Tensor, seen: Tensor, shift: Tensor) -> tuple[Tensor, Tensor]:
    """``cells [k, 49]`` and ``seen [k, 49]`` moved by ``shift [k, 2]`` (rows, columns) on the
    map: what falls off is dropped, what comes in is empty and unseen."""
    rows = torch.arange(W.SIZE, device=cells.device).view(1, -1, 1) - shift[:, :1, None]
    cols = torch.arange(W.SIZE, device=cells.device).view(1, 1, -1) - shift[:, 1:, None]
    inside = ((rows >= 0) & (rows < W.SIZE) & (cols >= 0) & (cols < W.SIZE)).flatten(1)
    source = (rows.clamp(0, W.SIZE - 1) * W.SIZE + cols.clamp(0, W.SIZE - 1)).flatten(1)
    return cells.gather(1, source) * inside, seen.gather(1, source) & inside


def belief_votes(formulas: Sequence[Formula], grid: Tensor, agent: Tensor, facing: Tensor,
                 actions: Tensor, seen: Tensor, m: int, generator: torch.Generator | None = None,
                 cache: TransitionCache | None = None, horizon: int = W.HORIZON,
                 position: bool = False) -> tuple[Tensor, Tensor]:
    """The share of ``m`` consistent maps that vote for each next action ``[n, 5]``, and the
    mean length of their shortest continuations ``[n]`` (0 where no map has one).

    Episode ``i`` started on ``(grid, agent, facing)[i]`` (grounded ``formulas[i]``), took
    ``actions[i]`` (``[n, t]``, the same ``t`` for all) and has seen the ``seen [n, 49]``
    cells. Each of its maps (:func:`consistent_layouts`, in a frame shifted by
    :func:`frame_shifts`: the robot does not know where it stands) votes for every action that
    begins a shortest continuation within the ``horizon - t`` steps left. Episodes that have
    seen every kind their formula names need one map (the rest only moves unseen obstacles and
    the frame).
    ``position=True``: the expert also knows where the robot stands (no frame shift).
    """
    n, t = actions.shape
    product = TransitionCache() if cache is None else cache
    required = named_kinds(formulas)
    on_grid = (grid.reshape(n, W.CELLS, 1) == torch.arange(1, W.N_OBJECTS + 1)) & seen[..., None]
    searching = (required & ~on_grid.any(1)).any(1)  # a named kind not seen yet
    maps = torch.where(searching, m, 1)
    owner = torch.arange(n).repeat_interleave(maps)  # episode of each map
    world, _ = W.start(grid, agent, facing)  # the rows and columns the robot has been on
    low, high = agent.clone(), agent.clone()
    for s in range(t):
        world, _ = W.step(world, actions[:, s])
        low, high = torch.minimum(low, world.agent), torch.maximum(high, world.agent)
    shift = (torch.zeros_like(low[owner]) if position
             else frame_shifts(low[owner], high[owner], generator))
    flat, known = shift_cells(grid.reshape(n, W.CELLS)[owner], seen[owner], shift)
    grids = consistent_layouts(flat.view(-1, W.SIZE, W.SIZE), known, required[owner], 1,
                               generator)
    world, obs = W.start(grids, agent[owner] + shift, facing[owner])
    code = letter_codes(obs.propositions)
    g = product.step(product.initial([formulas[i] for i in owner.tolist()]), code)
    for s in range(t):
        world, obs = W.step(world, actions[owner, s])
        code = letter_codes(obs.propositions)
        g = product.step(g, code)
    first, depth = shortest_continuations(product, world, code, g, horizon - t)
    votes = torch.zeros(n, N_ACTIONS).index_add_(0, owner, first.float())
    solved = torch.zeros(n).index_add_(0, owner, (depth > 0).float())
    total = torch.zeros(n).index_add_(0, owner, depth.float())
    return votes / maps[:, None], total / solved.clamp(min=1)


def belief_actions(formulas: Sequence[Formula], layouts: tuple[Tensor, Tensor, Tensor],
                   actions: Tensor, lengths: Tensor, m: int, seed: int = 0,
                   cache: TransitionCache | None = None, horizon: int = W.HORIZON,
                   position: bool = False) -> tuple[Tensor, Tensor]:
    """The expert's labels along given executions, in the format of
    :func:`~ltl_torchrl.data.oracle.optimal_actions`: ``optimal [N, T, 5]`` the most voted
    actions (every tie) and ``distance [N, T]`` the rounded mean continuation length, at each
    step ``t < lengths[i]`` of row ``i`` (replaying ``actions[i]`` from ``layouts[i]``)."""
    grid, agent, facing = layouts
    n, t_len = actions.shape
    gen = torch.Generator().manual_seed(seed)
    product = TransitionCache() if cache is None else cache
    optimal = torch.zeros(n, t_len, N_ACTIONS, dtype=torch.bool)
    distance = torch.zeros(n, t_len, dtype=torch.int64)
    world, _ = W.start(grid, agent, facing)
    seen = W.window_cells(agent)
    for t in range(t_len):
        rows = (lengths > t).nonzero()[:, 0]
        if len(rows) == 0:
            break
        votes, depth = belief_votes([formulas[i] for i in rows.tolist()], grid[rows],
                                    agent[rows], facing[rows], actions[rows, :t], seen[rows], m,
                                    gen, product, horizon, position)
        best = votes.max(1, keepdim=True).values
        optimal[rows, t] = (votes == best) & (best > 0)
        distance[rows, t] = torch.where(best[:, 0] > 0, depth.round().long().clamp(min=1), 0)
        world, _ = W.step(world, actions[:, t])
        seen |= W.window_cells(world.agent)
    return optimal, distance


def belief_rollout(formulas: Sequence[Formula | str], layouts: tuple[Tensor, Tensor, Tensor],
                   m: int, seed: int = 0, horizon: int = W.HORIZON, grounded: bool = False,
                   memory: bool = True, position: bool = False) -> tuple[list[list[int]], Tensor]:
    """Run the expert on every episode (lockstep, on its true map) until the formula holds,
    is violated, or ``horizon`` steps pass. Returns the actions taken per episode and success
    ``[n]`` bool (the docs/spec.md §2.7 episode rule).

    ``memory=False`` measures what remembering the seen cells is worth: the maps then agree
    only with the current window and the cells the robot has stood on, used or bumped into
    (so that the actions so far replay the same way); it still knows which rows and columns it
    has stood on (:func:`frame_shifts`). ``position=True``: it knows where the robot stands.
    """
    parsed = [parse(f) if isinstance(f, str) else f for f in formulas]
    parsed = parsed if grounded else [ground(f) for f in parsed]
    grid, agent, facing = layouts
    n = len(parsed)
    gen = torch.Generator().manual_seed(seed)
    product = TransitionCache()
    world, obs = W.start(grid, agent, facing)
    g = product.step(product.initial(parsed), letter_codes(obs.propositions))
    seen = W.window_cells(agent)
    path = torch.zeros(n, W.CELLS + 1, dtype=torch.bool)  # stood on, used, bumped (+ off-map)
    path.scatter_(1, W.flat_cell(agent)[:, None], True)
    taken = torch.zeros(n, 0, dtype=torch.int64)
    length = torch.zeros(n, dtype=torch.int64)
    success = product.accepting[g].clone()
    alive = ~success & ~product.dead[g]
    for _ in range(horizon):
        rows = alive.nonzero()[:, 0]
        if len(rows) == 0:
            break
        votes, _ = belief_votes([parsed[i] for i in rows.tolist()], grid[rows], agent[rows],
                                facing[rows], taken[rows], seen[rows], m, gen, product, horizon,
                                position)
        noise = torch.rand(votes.shape, generator=gen) * 0.5 / m  # ties at random
        action = torch.zeros(n, dtype=torch.int64)
        action[rows] = (votes + noise).argmax(1)
        taken = torch.cat([taken, action[:, None]], 1)
        length += alive.long()
        before = W.flat_cell(world.agent)
        world, obs = W.step(world, action)  # finished rows step too; their state is ignored
        g = torch.where(alive, product.step(g, letter_codes(obs.propositions)), g)
        here = W.flat_cell(world.agent)
        stayed = (action == W.USE) | (here == before)  # used, or bumped into the faced cell
        touched = W.faced_cell(here, world.facing).masked_fill(~stayed, W.CELLS)
        path.scatter_(1, torch.stack([here, touched], 1), True)
        now = W.window_cells(world.agent)
        seen = seen | now if memory else now | path[:, : W.CELLS]
        success |= alive & product.accepting[g]
        alive &= ~product.accepting[g] & ~product.dead[g]
    return [taken[i, : int(length[i])].tolist() for i in range(n)], success
