"""The automaton side of ``CraftTaskEnv`` (``envs.task``): a lazily filled transition table
over every (formula, DFA state) met so far, and the abstract-Craft subgoal distances behind the
potential-based shaping (docs/planner.md)."""

from __future__ import annotations

from collections import deque

import torch

from ltl_torchrl.envs import world as W
from ltl_torchrl.ltl import DFA
from ltl_torchrl.ltl.symbols import BASE_ATOMS, ITEMS, LANDMARKS

#: Subgoal steps given to (DFA state, held items) pairs the abstract search did not reach.
UNREACHED_SUBGOALS = 4


def task_potential(steps: torch.Tensor, targets: torch.Tensor | None,
                   distance: torch.Tensor) -> torch.Tensor:
    """``steps - 1 + min_{x in targets} distance_x / (width + height)`` (``[n]`` float32), the
    distance-to-go of a task: ``steps [n]`` abstract steps left (:func:`subgoal_distances`),
    ``targets [n, 6]`` bool the objects a first step of a shortest abstract path makes true
    (``BASE_ATOMS`` order), ``distance [n, 6]`` the world's Manhattan distances to them. No
    target (or ``targets=None``: the automaton term only) adds 0 to ``steps - 1``; ``steps = 0``
    (already accepting) gives 0."""
    steps = steps.to(torch.float32)
    value = (steps - 1).clamp(min=0)
    if targets is not None:
        big = float(W.ABSENT_DISTANCE)
        near = torch.where(targets, distance.to(torch.float32).clamp(max=big), big)
        frac = torch.where(targets.any(1), near.amin(1) / big, 0.0)
        value = value + torch.where(steps > 0, frac, 0.0)
    return value


ITEM_BIT = {a: 1 << i for i, a in enumerate(ITEMS)}
LANDMARK_SET = frozenset(LANDMARKS)
BASE_INDEX = {a: i for i, a in enumerate(BASE_ATOMS)}


def _abstract_moves(dfa: DFA, state: int, held: int) -> list[tuple[int, int, int]]:
    """One abstract Craft step from DFA ``state`` with items ``held`` (bit mask, ``ITEMS``
    order): ``(next state, next held, target bits)`` per distinct behaviour of the state's
    decision diagram. Held items stay true (nothing is ever dropped), at most one new item is
    picked up and at most one landmark is next to the robot per step, ``closer_*`` atoms are
    free, other names false. ``target bits`` (``BASE_ATOMS`` order) are the new item and the
    landmark the step makes true."""
    out = []
    stack = [(dfa.tree(state), 0, None)]
    while stack:
        node, new, landmark = stack.pop()
        if not isinstance(node, tuple):
            target = 0 if not new else 1 << BASE_INDEX[ITEMS[new.bit_length() - 1]]
            if landmark is not None:
                target |= 1 << BASE_INDEX[landmark]
            out.append((node, held | new, target))
            continue
        name, _, lo, hi = node
        if name in ITEM_BIT:
            bit = ITEM_BIT[name]
            if (held | new) & bit:
                stack.append((hi, new, landmark))
            else:
                stack.append((lo, new, landmark))
                if not new:
                    stack.append((hi, bit, landmark))
        elif name in LANDMARK_SET:
            if landmark is None:
                stack += ((lo, new, None), (hi, new, name))
            else:
                stack.append((hi if landmark == name else lo, new, landmark))
        elif name.startswith("closer_"):
            stack += ((lo, new, landmark), (hi, new, landmark))
        else:
            stack.append((lo, new, landmark))
    return out


def subgoal_distances(dfa: DFA) -> dict[tuple[int, int], tuple[int, int]]:
    """``{(DFA state, held bits): (steps, target bits)}`` over the abstract Craft steps of
    :func:`_abstract_moves` reachable from the initial state with nothing held: the fewest
    steps to an accepting state (``0`` there; pairs that cannot reach one are left out) and the
    union of the target bits of the first steps of shortest paths.

    Example: ``F (apple & F orange)`` grounded needs two steps with nothing held (apple, then
    orange: one new item per step), one once the apple is held.
    """
    start = (dfa.initial, 0)
    order, seen, succ = [start], {start}, {}
    i = 0
    while i < len(order):
        node = order[i]
        i += 1
        if dfa.accepting(node[0]):
            continue
        succ[node] = moves = _abstract_moves(dfa, *node)
        for q, h, _ in moves:
            if (q, h) not in seen:
                seen.add((q, h))
                order.append((q, h))
    preds: dict[tuple[int, int], list[tuple[int, int]]] = {}
    for node, moves in succ.items():
        for q, h, _ in moves:
            preds.setdefault((q, h), []).append(node)
    steps = {node: 0 for node in order if dfa.accepting(node[0])}
    queue = deque(steps)
    while queue:
        node = queue.popleft()
        for p in preds.get(node, ()):
            if p not in steps:
                steps[p] = steps[node] + 1
                queue.append(p)
    out = {}
    for node, d in steps.items():
        targets = 0
        if d:
            for q, h, t in succ[node]:
                if steps.get((q, h)) == d - 1:
                    targets |= t
        out[node] = (d, targets)
    return out


class TransitionTable:
    """Flat, lazily filled transition table over every (formula, DFA state) met so far.

    Global state ``g`` stands for ``(formula, local DFA state)``; its letters occupy
    ``next[row_start[g] : row_start[g] + 2 ** len(dfa.props)]`` (``-1``: not computed yet).
    ``weights[f, p]`` is the letter bit of proposition column ``p`` for formula ``f``. Every
    tensor grows by doubling; entries past the counts are unused.

    After :meth:`enable_potentials` (``potentials``), ``subgoals[g, held] [int64]`` and
    ``targets[g, held, 6] [bool]`` hold :func:`subgoal_distances` of each global state per
    held-item mask (``held``: bit ``i`` = ``ITEMS[i]`` held; unreached pairs:
    :data:`UNREACHED_SUBGOALS` steps, no target).
    """

    def __init__(self, device: torch.device):
        self.device = device
        self.potentials = False
        n_held = 1 << len(ITEMS)
        self.subgoals = torch.full((64, n_held), UNREACHED_SUBGOALS, dtype=torch.int64,
                                   device=device)
        self.targets = torch.zeros(64, n_held, len(BASE_ATOMS), dtype=torch.bool, device=device)
        self._subgoals: list[dict] = []  # per formula: subgoal_distances
        self.next = torch.full((1 << 12,), -1, dtype=torch.int32, device=device)
        self.size = 0  # used entries of `next`
        self.row_start = torch.zeros(64, dtype=torch.int64, device=device)
        self.accepting = torch.zeros(64, dtype=torch.bool, device=device)
        self.dead = torch.zeros(64, dtype=torch.bool, device=device)
        self.weights = torch.zeros(64, W.N_PROPOSITIONS, dtype=torch.int64, device=device)
        self.initial = torch.zeros(64, dtype=torch.int64, device=device)
        self._dfas: list = []
        self._global: dict[tuple[int, int], int] = {}
        self._local: list[tuple[int, int]] = []  # global state -> (formula, local state)

    def add_formula(self, dfa) -> None:
        f = len(self._dfas)
        self._dfas.append(dfa)
        self._subgoals.append(subgoal_distances(dfa) if self.potentials else {})
        self.weights = grow_rows(self.weights, f + 1, 0)
        self.initial = grow_rows(self.initial, f + 1, 0)
        for j, col in enumerate(dfa.prop_indices):
            if col >= 0:  # propositions outside PROPOSITIONS are never true in Craft
                self.weights[f, col] = 1 << j
        self.initial[f] = self._state(f, dfa.initial)

    def _state(self, f: int, local: int) -> int:
        g = self._global.get((f, local))
        if g is None:
            dfa = self._dfas[f]
            g = self._global[(f, local)] = len(self._local)
            self._local.append((f, local))
            width = 1 << len(dfa.props)
            self.next = grow_rows(self.next, self.size + width, -1)
            self.row_start = grow_rows(self.row_start, g + 1, 0)
            self.accepting = grow_rows(self.accepting, g + 1, False)
            self.dead = grow_rows(self.dead, g + 1, False)
            self.row_start[g] = self.size
            self.accepting[g] = dfa.accepting(local)
            self.dead[g] = dfa.dead(local)
            self.size += width
            if self.potentials:
                self._fill_subgoals(g)
        return g

    def enable_potentials(self) -> None:
        """Keep the ``subgoals``/``targets`` rows of every state from now on, and fill them in
        for the formulas and states met so far (the shaping potential reads them; without it
        the abstract search is never run). Idempotent."""
        if self.potentials:
            return
        self.potentials = True
        self._subgoals = [subgoal_distances(dfa) for dfa in self._dfas]
        for g in range(self.num_states):
            self._fill_subgoals(g)

    def _fill_subgoals(self, g: int) -> None:
        f, local = self._local[g]
        self.subgoals = grow_rows(self.subgoals, g + 1, UNREACHED_SUBGOALS)
        self.targets = grow_rows(self.targets, g + 1, False)
        hits = [self._subgoals[f].get((local, held), (UNREACHED_SUBGOALS, 0))
                for held in range(self.subgoals.shape[1])]
        self.subgoals[g] = torch.tensor([d for d, _ in hits])
        self.targets[g] = torch.tensor(
            [[bool(t >> k & 1) for k in range(len(BASE_ATOMS))] for _, t in hits]
        )

    @property
    def num_states(self) -> int:
        return len(self._local)

    def letters(self, formula_id: torch.Tensor, propositions: torch.Tensor) -> torch.Tensor:
        """The letter ``[n]`` of each row's propositions ``[n, 12]`` for its formula's DFA."""
        weights = self.weights.index_select(0, formula_id)
        return (weights * propositions).sum(1)

    def step(self, state: torch.Tensor, letter: torch.Tensor) -> torch.Tensor:
        """Next global states ``[n]`` int64; fills the missing table entries first."""
        index = self.row_start.index_select(0, state) + letter
        nxt = self.next.index_select(0, index)
        missing = nxt < 0
        if missing.any():
            pairs = torch.stack([state[missing], letter[missing]], 1).unique(dim=0)
            for g, letter_ in pairs.tolist():
                f, local = self._local[g]
                target = self._state(f, self._dfas[f].step(local, letter_))
                self.next[int(self.row_start[g]) + letter_] = target
            nxt = self.next.index_select(0, index)
        return nxt.to(torch.int64)


def grow_rows(x: torch.Tensor, size: int, fill) -> torch.Tensor:
    """``x`` with at least ``size`` rows (capacity doubling, new rows ``fill``)."""
    if size <= x.shape[0]:
        return x
    grown = x.new_full((max(size, 2 * x.shape[0]), *x.shape[1:]), fill)
    grown[: x.shape[0]] = x
    return grown
