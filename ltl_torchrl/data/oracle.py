"""The demonstration oracle: the shortest action sequence whose trace satisfies a formula.

Breadth-first search over the product of the Craft world and the formula's automaton, batched
in torch over many problems at once and stepped with the world's own
:func:`ltl_torchrl.envs.world.step` (the rules exist once, in ``world.py``):

- The automaton of a formula is the product of the DFAs (:func:`ltl_torchrl.ltl.dfa_for`) of its
  top-level ``&``/``|`` components (the whole formula when it has ``!`` or ``X``), see
  :class:`~ltl_torchrl.data.product.TransitionCache`.
- The frontier is a :class:`~ltl_torchrl.envs.world.World` batch (one row per product state,
  with its problem and its automaton state). Each depth expands every row by the 5 actions.
- Letters come from the ``propositions`` the world observes; transitions are looked up in a
  lazily filled tensor table keyed by ``(automaton state, letter restricted to the atoms the
  state still mentions)``; only misses go to Python (``DFA.step``).
- Rows in a state the automaton proves dead are dropped. Duplicates are merged with an int64 key of
  what the future depends on: problem, robot cell, facing, items picked up (which also fixes
  the grid, the inventory and the distances), the ``closer_*`` bits the automaton state still
  mentions, and the automaton state. States seen at an earlier depth are dropped too.
- Among duplicates a random one survives (its parent and action), and the first depth with an
  accepting row solves the problem, at a random accepting row; the randomness comes from a
  seeded ``torch.Generator``, so ties between equally short sequences are broken at random
  but reproducibly.
- The path is read back through the stored parents.
- :func:`optimal_actions` runs the same search from every state along given executions (the
  labels of DAgger). Each row carries the first actions that reach it, pooled over the
  duplicates merged into it, so a solved problem knows every action that begins a shortest
  solution, not only the one read back.

A trace is the propositions observed at steps ``0..T`` (step 0 is the start state, docs/spec.md §1).
Formulas are given *grounded* (``ltl.ground``); the oracle checks exactly what it is given.

Examples:
    >>> from ltl_torchrl.envs.maps import Map
    >>> from ltl_torchrl.ltl import ground, parse
    >>> m = Map(agent=(3, 3), facing="down", objects={"apple": (1, 3)})
    >>> r = solve(ground(parse("F apple")), m, torch.Generator().manual_seed(0))
    >>> r.actions
    ['up', 'use']
    >>> r.trace[-1]
    ['apple', 'closer_apple']
"""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass

import torch
from torch import Tensor

from ltl_torchrl.data.product import (
    STATE_BITS,
    TransitionCache,
    code_to_props,
    letter_codes,
    step_codes,
)
from ltl_torchrl.envs import world as W
from ltl_torchrl.envs.maps import Map, maps_to_layout
from ltl_torchrl.ltl import ACTIONS, Formula, parse

N_ACTIONS = len(ACTIONS)
ROWS_PER_STEP = 1 << 16  # frontier rows expanded per world.step call (memory bound)

# Dedup key layout (low to high bits): cell 6 | facing 2 | picked items 3 | closer 6 |
# automaton state 23 | problem (within one search) up to 23.
_CELL_BITS, _FACING_BITS, _PICKED_BITS, _CLOSER_BITS = 6, 2, 3, 6
_STATE_SHIFT = _CELL_BITS + _FACING_BITS + _PICKED_BITS + _CLOSER_BITS
_PROBLEM_SHIFT = _STATE_SHIFT + STATE_BITS


@dataclass(frozen=True)
class Solution:
    """A demonstration found by the oracle.

    ``actions``: names from ``ACTIONS``; ``trace``: the true propositions at steps
    ``0..len(actions)`` (``PROPOSITIONS`` order), so ``len(trace) == len(actions) + 1``;
    ``at_start``: the formula already holds on the start state (``actions == []``).
    """

    actions: list[str]
    trace: list[list[str]]
    at_start: bool = False


def take_rows(world: W.World, index: Tensor) -> W.World:
    """The rows ``index`` of every field of ``world``."""
    return W.World(*(t.index_select(0, index) for t in world))


def _cat(worlds: Sequence[W.World]) -> W.World:
    return W.World(*(torch.cat(ts) for ts in zip(*worlds, strict=True)))


def _one_per_group(group: Tensor, generator: torch.Generator | None) -> Tensor:
    """Index of one uniformly random member of each distinct value of ``group [n]``, ordered by
    value."""
    perm = torch.randperm(len(group), generator=generator)
    order = perm[group[perm].argsort(stable=True)]
    sorted_group = group[order]
    first = torch.ones_like(sorted_group, dtype=torch.bool)
    first[1:] = sorted_group[1:] != sorted_group[:-1]
    return order[first]


def _isin_sorted(values: Tensor, sorted_sets: Sequence[Tensor]) -> Tensor:
    found = torch.zeros_like(values, dtype=torch.bool)
    for s in sorted_sets:
        if len(s):
            pos = torch.searchsorted(s, values).clamp_(max=len(s) - 1)
            found |= s[pos] == values
    return found


def solve_batch(
    formulas: Sequence[Formula | str],
    layouts: Sequence[Map] | tuple[Tensor, Tensor, Tensor],
    generator: torch.Generator | None = None,
    horizon: int = W.HORIZON,
    max_problems: int = 512,
    stats: dict | None = None,
    cache: TransitionCache | None = None,
) -> list[Solution | None]:
    """Shortest demonstrations for many ``(grounded formula, start map)`` problems at once.

    Args:
        formulas: one grounded formula per problem (``Formula`` or infix text).
        layouts: a list of :class:`~ltl_torchrl.envs.maps.Map`, or the tensors
            ``(grid [n,7,7], agent [n,2], facing [n])`` of ``layout.sample_layout``.
        generator: source of the tie-breaking randomness (``None``: torch's global one).
        horizon: longest sequence searched (docs/spec.md §2: 20).
        max_problems: problems searched together (bounds memory). The lengths found do not
            depend on it; which of several equally short sequences is returned may.
        stats: if given, counters ``expanded`` (rows stepped), ``states`` (distinct product
            states kept) and ``dfa_misses`` are added to it.
        cache: a :class:`TransitionCache` to reuse across calls (default: a fresh one).

    Returns:
        Per problem, a :class:`Solution` (with ``at_start=True`` and no actions if the formula
        already holds at step 0), or ``None`` if no sequence of at most ``horizon`` actions
        satisfies it.
    """
    if not 0 < max_problems <= 1 << (63 - _PROBLEM_SHIFT):
        raise ValueError(f"max_problems must be in 1..{1 << (63 - _PROBLEM_SHIFT)}")
    parsed = [parse(f) if isinstance(f, str) else f for f in formulas]
    if isinstance(layouts, tuple):
        grid, agent, facing = layouts
    else:
        grid, agent, facing = maps_to_layout(list(layouts))
    n = len(parsed)
    if grid.shape[0] != n:
        raise ValueError(f"{n} formulas but {grid.shape[0]} layouts")
    product = TransitionCache() if cache is None else cache
    initial = product.initial(parsed)
    misses = product.misses
    counters = {"expanded": 0, "states": 0, "dfa_misses": 0}
    world, obs = W.start(grid, agent, facing)
    code0 = letter_codes(obs.propositions)
    g0 = product.step(initial, code0)
    out: list[Solution | None] = []
    for lo in range(0, n, max_problems):
        rows = torch.arange(lo, min(n, lo + max_problems))
        out += _search(product, take_rows(world, rows), code0[rows], g0[rows], generator, horizon,
                       counters)[0]
    counters["dfa_misses"] = product.misses - misses
    if stats is not None:
        for k, v in counters.items():
            stats[k] = stats.get(k, 0) + v
    return out


def solve(
    formula: Formula | str,
    layout: Map,
    generator: torch.Generator | None = None,
    horizon: int = W.HORIZON,
) -> Solution | None:
    """The shortest demonstration of one grounded formula on one map (see :func:`solve_batch`)."""
    return solve_batch([formula], [layout], generator, horizon)[0]


def optimal_actions(
    formulas: Sequence[Formula | str],
    layouts: Sequence[Map] | tuple[Tensor, Tensor, Tensor],
    actions: Tensor,
    lengths: Tensor,
    horizon: int = W.HORIZON,
    max_problems: int = 512,
    cache: TransitionCache | None = None,
) -> tuple[Tensor, Tensor]:
    """The oracle's advice along given executions (the labels of DAgger).

    Row ``i`` replays ``actions[i, :lengths[i]]`` from ``layouts[i]``; at each step
    ``t < lengths[i]`` the state reached (world and automaton state) is searched, within the
    ``horizon - t`` steps left, for the shortest continuations that satisfy ``formulas[i]``.

    Returns:
        ``optimal`` bool ``[N, T, 5]``: the actions that begin one of those shortest
        continuations (every tie, not one), and ``distance`` int64 ``[N, T]``: their length;
        both empty / 0 where no continuation exists (or the formula already holds), and at
        ``t >= lengths[i]``. ``T = actions.shape[1]``.
    """
    parsed = [parse(f) if isinstance(f, str) else f for f in formulas]
    grid, agent, facing = layouts if isinstance(layouts, tuple) else maps_to_layout(list(layouts))
    n, t_len = actions.shape
    if not grid.shape[0] == n == len(parsed) == len(lengths):
        raise ValueError(f"{len(parsed)} formulas, {grid.shape[0]} layouts, {n} action rows "
                         f"and {len(lengths)} lengths: need one of each per row")
    product = TransitionCache() if cache is None else cache
    world, obs = W.start(grid, agent, facing)
    code = letter_codes(obs.propositions)
    g = product.step(product.initial(parsed), code)
    optimal = torch.zeros(n, t_len, N_ACTIONS, dtype=torch.bool)
    distance = torch.zeros(n, t_len, dtype=torch.int64)
    for t in range(t_len):
        here = (lengths > t).nonzero()[:, 0]
        optimal[here, t], distance[here, t] = shortest_continuations(
            product, take_rows(world, here), code[here], g[here], horizon - t, max_problems)
        if t + 1 < t_len:
            world, code = step_codes(world, actions[:, t])
            g = product.step(g, code)
    return optimal, distance


def shortest_continuations(product: TransitionCache, world: W.World, code: Tensor, g: Tensor,
                           horizon: int, max_problems: int = 512) -> tuple[Tensor, Tensor]:
    """From each state (``world`` rows, letters ``code [n]`` just observed, automaton states
    ``g [n]`` after them), the actions that begin a shortest continuation satisfying the
    formula within ``horizon`` steps ``[n, 5]`` bool (every tie) and its length ``[n]`` (0: none,
    or the formula already holds)."""
    n = len(g)
    first = torch.zeros(n, N_ACTIONS, dtype=torch.bool)
    depth = torch.zeros(n, dtype=torch.int64)
    counters = {"expanded": 0, "states": 0, "dfa_misses": 0}
    gen = torch.Generator().manual_seed(0)  # ties are pooled, so the result does not depend on it
    for chunk in torch.arange(n).split(max_problems):
        _, first[chunk], depth[chunk] = _search(product, take_rows(world, chunk), code[chunk],
                                                g[chunk], gen, horizon, counters)
    return first, depth


def _group_or(group: Tensor, bits: Tensor) -> Tensor:
    """Per distinct value of ``group [n]`` (ordered by value), the OR of its rows of
    ``bits [n, k]`` (bool)."""
    _, inverse = torch.unique(group, return_inverse=True)
    out = torch.zeros(int(inverse.max()) + 1 if len(group) else 0, bits.shape[1],
                      dtype=torch.int64)
    return out.index_add_(0, inverse, bits.long()) > 0


def _search(product, world, code0, g0, generator, horizon, counters):
    """BFS for one batch of problems from ``world`` (letters ``code0`` just observed, automaton
    states ``g0`` after them; see the module docstring).

    Returns the :class:`Solution` per problem, the first actions of every shortest
    solution ``[n, 5]`` bool and the solutions' length ``[n]`` (0: none, or solved at the start).
    """
    n = len(g0)
    results: list[Solution | None] = [None] * n
    first_actions = torch.zeros(n, N_ACTIONS, dtype=torch.bool)
    distance = torch.zeros(n, dtype=torch.int64)
    at_start = product.accepting[g0]
    for p in at_start.nonzero()[:, 0].tolist():
        results[p] = Solution([], [code_to_props(int(code0[p]))], at_start=True)
    alive = ~at_start & ~product.dead[g0]
    rows = alive.nonzero()[:, 0]
    prob, g = rows, g0[rows]
    world = take_rows(world, rows)
    # per depth: parent row in the previous depth, action taken, letter code observed
    levels = [(torch.full_like(rows, -1), torch.full_like(rows, -1), code0[rows])]
    visited = [state_key(prob, world, g, product)]
    visited[0], order = visited[0].sort()
    prob, g, world = prob[order], g[order], take_rows(world, order)
    levels[0] = tuple(t[order] for t in levels[0])
    first = torch.zeros(len(prob), N_ACTIONS, dtype=torch.bool)  # first actions reaching a row
    counters["states"] += len(prob)
    solved: list[tuple[int, int, Tensor, Tensor, Tensor]] = []  # (depth, problems, row, act, code)
    for depth in range(1, horizon + 1):
        if len(prob) == 0:
            break
        parts, chunks = [], []
        for lo in range(0, len(prob), ROWS_PER_STEP):
            idx = torch.arange(lo, min(len(prob), lo + ROWS_PER_STEP))
            parent = idx.repeat_interleave(N_ACTIONS)
            action = torch.arange(N_ACTIONS).repeat(len(idx))
            nxt, code = step_codes(take_rows(world, parent), action)
            g_next = product.step(g[parent], code)
            live = (~product.dead[g_next]).nonzero()[:, 0]
            key = state_key(prob[parent[live]], _take_key_fields(nxt, live), g_next[live], product)
            parts.append((parent[live], action[live], code[live], g_next[live], key))
            chunks.append((nxt, live))
            counters["expanded"] += len(parent)
        parent, action, code, g_next, key = (torch.cat(ts) for ts in zip(*parts, strict=True))
        cand_prob = prob[parent]
        cand_first = (torch.nn.functional.one_hot(action, N_ACTIONS).bool() if depth == 1
                      else first[parent])
        cand = torch.arange(len(parent))  # position among the live candidates of this depth
        # problems with an accepting row at this depth are solved, at a random accepting row
        acc = product.accepting[g_next].nonzero()[:, 0]
        if len(acc):
            pick = acc[_one_per_group(cand_prob[acc], generator)]
            solved.append((depth, cand_prob[pick], parent[pick], action[pick], code[pick]))
            first_actions[cand_prob[pick]] = _group_or(cand_prob[acc], cand_first[acc])
            distance[cand_prob[pick]] = depth
            done = torch.zeros(n, dtype=torch.bool)
            done[cand_prob[pick]] = True
            cand = (~done[cand_prob]).nonzero()[:, 0]
        new = cand[~_isin_sorted(key[cand], visited)]
        keep = new[_one_per_group(key[new], generator)]  # ordered by key
        first = _group_or(key[new], cand_first[new])  # duplicates pool their first actions
        prob, g = cand_prob[keep], g_next[keep]
        world = _gather_chunks(chunks, keep)
        levels.append((parent[keep], action[keep], code[keep]))
        visited.append(key[keep])
        counters["states"] += len(keep)
    for depth, problems, row, act, code in solved:
        actions = [act]
        codes = [code]
        for level in range(depth - 1, 0, -1):
            par, a, c = levels[level]
            actions.append(a[row])
            codes.append(c[row])
            row = par[row]
        codes.append(levels[0][2][row])
        actions_t = torch.stack(actions[::-1], 1).tolist()  # [k, depth]
        codes_t = torch.stack(codes[::-1], 1).tolist()  # [k, depth + 1]
        for p, a, c in zip(problems.tolist(), actions_t, codes_t, strict=True):
            results[p] = Solution([ACTIONS[i] for i in a], [code_to_props(x) for x in c])
    return results, first_actions, distance


def _take_key_fields(world: W.World, index: Tensor) -> W.World:
    """The rows ``index`` of the fields :func:`state_key` reads (the grid is left out: cheap)."""
    return world._replace(
        grid=world.grid[:0],
        agent=world.agent[index],
        facing=world.facing[index],
        inventory=world.inventory[index],
        closer=world.closer[index],
    )


def _gather_chunks(chunks: Sequence[tuple[W.World, Tensor]], positions: Tensor) -> W.World:
    """Rows at ``positions`` of the concatenation of ``chunk_world[rows]`` over the chunks."""
    if len(chunks) == 1:
        world, rows = chunks[0]
        return take_rows(world, rows[positions])
    order = positions.argsort()
    taken, offset, ordered = [], 0, positions[order]
    for world, rows in chunks:
        mine = ordered[(ordered >= offset) & (ordered < offset + len(rows))] - offset
        taken.append(take_rows(world, rows[mine]))
        offset += len(rows)
    return take_rows(_cat(taken), order.argsort())


def state_key(prob: Tensor, world: W.World, g: Tensor, product: TransitionCache) -> Tensor:
    """The int64 dedup key of product states (see the layout at the top of the module)."""
    cell = W.flat_cell(world.agent)
    picked = ((world.inventory > 0).long() << torch.arange(W.N_ITEMS)).sum(1)
    closer = (world.closer.long() << torch.arange(W.N_OBJECTS)).sum(1) & product.closer_mask[g]
    return (
        cell
        | world.facing << _CELL_BITS
        | picked << (_CELL_BITS + _FACING_BITS)
        | closer << (_CELL_BITS + _FACING_BITS + _PICKED_BITS)
        | g << _STATE_SHIFT
        | prob << _PROBLEM_SHIFT
    )
