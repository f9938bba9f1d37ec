"""A DFA per formula, determinised lazily from progression: one shared, cached automaton per
formula, so checking many traces (env steps, demos, oracle search) costs a dict lookup a step.

Each state's transitions are computed at once as a decision diagram (``diagrams.py``) over
the propositions of the current letter, so exploring a state costs its number of distinct
behaviours, not ``2**k`` letters.
"""

from __future__ import annotations

from collections import deque
from collections.abc import Collection, Iterable, Sequence
from functools import lru_cache

import numpy as np

from .diagrams import Diagrams, Node
from .formula import Formula
from .progression import FALSE_D, TRUE_D, dnf_final, dnf_formula, step_state, to_dnf
from .semantics import check_step
from .symbols import PROPOSITIONS

_PROP_INDEX = {p: i for i, p in enumerate(PROPOSITIONS)}


def _positive_without_next(f: Formula) -> bool:
    return all(g.op not in ("!", "X") for g in f.subformulas())


class DFA:
    """Deterministic automaton of ``formula`` over letters ``int`` (bit ``j`` = ``props[j]``).

    ``DFA(f)`` returns the shared instance for ``f`` (see ``dfa_for``); states are discovered on
    demand by ``step`` and all at once by ``explore``.

    - ``props``: propositions ``f`` mentions, in ``PROPOSITIONS`` order, others sorted after;
      ``prop_indices[j]`` is the column of ``props[j]`` in the env's ``propositions`` tensor
      (``-1`` for names outside ``PROPOSITIONS``).
    - state ``0`` = nothing read yet (never accepting: LTL_f traces are non-empty).
    - ``accepting(s)``: the trace read so far satisfies ``f``.
    - ``dead(s)``: no continuation (including none) can satisfy ``f``.  Exact: a state whose
      progression is ``false`` is dead; in the fragment without ``!`` and ``X`` every other
      state is live (the all-true letter satisfies any positive obligation); with ``!``/``X``
      the first ``dead`` query on a non-``false`` state explores the DFA and uses reachability.

    >>> from ltl_torchrl.ltl import parse
    >>> dfa = DFA(parse("F apple & G !pear"))
    >>> dfa.props
    ('apple', 'pear')
    >>> s = dfa.step(dfa.initial, 0b01)           # apple, not pear
    >>> dfa.accepting(s), dfa.dead(dfa.step(s, 0b10))
    (True, True)
    """

    initial = 0

    def __new__(cls, formula: Formula) -> DFA:
        return dfa_for(formula)

    def __reduce__(self):  # unpickles to the (cached) DFA of the same formula
        return (dfa_for, (self.formula,))

    @classmethod
    def _build(cls, formula: Formula) -> DFA:
        if not isinstance(formula, Formula):
            raise TypeError(f"DFA expects a Formula, got {type(formula).__name__}")
        self = object.__new__(cls)
        self.formula = formula
        atoms = formula.atoms()
        self.props = tuple(p for p in PROPOSITIONS if p in atoms) + tuple(
            sorted(atoms.difference(PROPOSITIONS))
        )
        self.prop_indices = tuple(_PROP_INDEX.get(p, -1) for p in self.props)
        self._bit = {p: 1 << j for j, p in enumerate(self.props)}
        self._diagrams = Diagrams(self._bit)
        self._ids: dict = {}  # DNF -> state, for states after at least one letter
        self._dnfs: list = []
        self._accepting: list[bool] = []
        self._sink: list[bool | None] = []  # acceptance of the absorbing true/false states
        self._roots: list = []  # decision diagram of each state's transitions (lazy)
        self._trees: list = []  # the same with state-id leaves, for `tree`
        self._masks: list[int] = []  # bits the diagram tests (-1 until it is built)
        self._trans: list[dict[int, int]] = []  # masked letter -> state, filled by `step`
        self._by_set: list[dict[frozenset, int]] = []  # frozenset step -> state, for `accepts`
        self._explored = False
        self._live: set[int] | None = None
        self._dead_is_false = _positive_without_next(formula)
        self._add(to_dnf(formula), accepting=False)
        return self

    # ---- construction ----------------------------------------------------------------
    def _add(self, dnf, accepting: bool) -> int:
        self._dnfs.append(dnf)
        self._accepting.append(accepting)
        self._sink.append(True if dnf == TRUE_D else (False if dnf == FALSE_D else None))
        self._roots.append(None)
        self._trees.append(None)
        self._masks.append(-1)
        self._trans.append({})
        self._by_set.append({})
        return len(self._dnfs) - 1

    def _state_of(self, dnf) -> int:
        """The id of the state (after at least one letter) whose obligation is ``dnf``."""
        s = self._ids.get(dnf)
        if s is None:
            s = self._ids[dnf] = self._add(dnf, dnf_final(dnf))
            self._live = None
        return s

    def _root(self, state: int):
        """The state's transition diagram, built on first use."""
        root = self._roots[state]
        if root is None:
            dg = self._diagrams
            root = self._roots[state] = step_state(self._dnfs[state], dg, dg.steps)
            mask, stack, seen = 0, [root], set()
            while stack:
                n = stack.pop()
                if type(n) is Node and id(n) not in seen:
                    seen.add(id(n))
                    mask |= 1 << n.var
                    stack += (n.lo, n.hi)
            self._masks[state] = mask
        return root

    def _successor(self, state: int, letter: int) -> int:
        """Follow the diagram for ``letter`` and cache the transition."""
        n = self._root(state)
        while type(n) is Node:
            n = n.hi if letter >> n.var & 1 else n.lo
        nxt = self._state_of(n)
        self._trans[state][letter & self._masks[state]] = nxt
        return nxt

    def tree(self, state: int):
        """All transitions of ``state``: a leaf is a successor state id, a node
        ``(name, bit, if_false, if_true)`` tests one proposition (only those that matter)."""
        t = self._trees[state]
        if t is None:
            memo: dict[int, object] = {}

            def conv(n):
                if type(n) is not Node:
                    return self._state_of(n)
                r = memo.get(id(n))
                if r is None:
                    r = memo[id(n)] = (self.props[n.var], 1 << n.var, conv(n.lo), conv(n.hi))
                return r

            t = self._trees[state] = conv(self._root(state))
        return t

    def successors(self, state: int) -> set[int]:
        """Every state reachable from ``state`` in one letter."""
        out, stack, seen = set(), [self._root(state)], set()
        while stack:
            n = stack.pop()
            if type(n) is Node:
                if id(n) not in seen:
                    seen.add(id(n))
                    stack += (n.lo, n.hi)
            else:
                out.add(self._state_of(n))
        return out

    def explore(self) -> DFA:
        """Discover every reachable state (idempotent); returns ``self``."""
        if self._explored:
            return self
        seen, queue = {0}, deque([0])
        while queue:
            for t in self.successors(queue.popleft()):
                if t not in seen:
                    seen.add(t)
                    queue.append(t)
        self._explored = True
        self._diagrams = None  # every root is built: the construction tables can go
        return self

    # ---- queries ---------------------------------------------------------------------
    @property
    def num_states(self) -> int:
        """States discovered so far (all reachable ones after ``explore``)."""
        return len(self._dnfs)

    def step(self, state: int, letter: int) -> int:
        """The state after reading ``letter`` in ``state`` (cached per tested bits)."""
        nxt = self._trans[state].get(letter & self._masks[state])
        return self._successor(state, letter) if nxt is None else nxt

    def accepting(self, state: int) -> bool:
        """Whether the trace read so far satisfies the formula."""
        return self._accepting[state]

    def dead(self, state: int) -> bool:
        """Whether no continuation (including the empty one) can satisfy the formula."""
        if not self._dnfs[state]:
            return True
        if self._dead_is_false:
            return False
        if self._live is None:
            self._live = self._live_states()
        return state not in self._live

    def _live_states(self) -> set[int]:
        self.explore()
        preds: list[set[int]] = [set() for _ in range(self.num_states)]
        for s in range(self.num_states):
            for t in self.successors(s):
                preds[t].add(s)
        live = {s for s, a in enumerate(self._accepting) if a}
        stack = list(live)
        while stack:
            for p in preds[stack.pop()]:
                if p not in live:
                    live.add(p)
                    stack.append(p)
        return live

    def state_formula(self, state: int) -> Formula:
        """The obligation left in ``state`` (the formula itself for state 0)."""
        return self.formula if state == 0 else dnf_formula(self._dnfs[state])

    def state_atoms(self, state: int) -> frozenset[str]:
        """Propositions whose truth at the next letter can change the successor of ``state``."""
        self._root(state)
        return frozenset(p for p, b in self._bit.items() if b & self._masks[state])

    # ---- traces ----------------------------------------------------------------------
    def letter(self, props: Iterable[str]) -> int:
        """The letter of a set of true proposition names (unknown names are ignored; a ``str``
        or a non-name raises ``TypeError``, :func:`~ltl_torchrl.ltl.semantics.check_step`)."""
        check_step(props)
        bit, b = self._bit, 0
        for p in props:
            b |= bit.get(p, 0)
        return b

    def letter_from_vector(self, propositions: Sequence[bool]) -> int:
        """The letter of one row of the env's ``propositions`` (``PROPOSITIONS`` order)."""
        b = 0
        for j, i in enumerate(self.prop_indices):
            if i >= 0 and propositions[i]:
                b |= 1 << j
        return b

    def letters_from_array(self, propositions: np.ndarray) -> np.ndarray:
        """Letters ``[...]`` int64 of env propositions ``[..., 12]`` bool (``PROPOSITIONS``
        order); names outside ``PROPOSITIONS`` count as false."""
        cols = [i for i in self.prop_indices if i >= 0]
        weights = np.array([1 << j for j, i in enumerate(self.prop_indices) if i >= 0],
                           dtype=np.int64)
        return (np.asarray(propositions)[..., cols].astype(np.int64) * weights).sum(-1)

    def run_letters(self, letters: Iterable[int]) -> list[bool]:
        """Acceptance after each letter."""
        out, s = [], 0
        masks, trans, acc = self._masks, self._trans, self._accepting
        for letter in letters:
            nxt = trans[s].get(letter & masks[s])
            s = self._successor(s, letter) if nxt is None else nxt
            out.append(acc[s])
        return out

    def run(self, trace: Iterable[Collection[str]]) -> list[bool]:
        """Acceptance after each step of ``trace`` (sets of true propositions)."""
        return self.run_letters(self.letter(sigma) for sigma in trace)

    def accepts(self, trace: Sequence[Collection[str]]) -> bool:
        """Whether the non-empty ``trace`` satisfies the formula (same answer as ``accepts``).

        Steps given as frozensets hit a per-state cache (frozenset -> next state); other
        collections are converted to letters first (and checked: ``TypeError`` for ``str``).
        """
        if isinstance(trace, str | bytes):
            raise TypeError(f"a trace is a sequence of steps (sets of names), not the str "
                            f"{trace!r}")
        if len(trace) == 0:
            raise ValueError("LTL_f traces are non-empty")
        s = 0
        by_set, sink = self._by_set, self._sink
        for sigma in trace:
            try:
                s = by_set[s][sigma]
            except (KeyError, TypeError):  # first time this set is seen here, or not hashable
                nxt = self.step(s, self.letter(sigma))
                if type(sigma) is frozenset and len(by_set[s]) < 4096:
                    by_set[s][sigma] = nxt
                s = nxt
            if sink[s] is not None:
                return sink[s]
        return self._accepting[s]

    def tables(self) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """Dense ``(next [S, 2**k] int32, accepting [S] bool, dead [S] bool)`` for batched use."""
        k = len(self.props)
        if k > 20:
            raise ValueError(f"{k} propositions: a dense table would have 2**{k} columns")
        self.explore()
        nxt = np.empty((self.num_states, 1 << k), dtype=np.int32)
        for s in range(self.num_states):
            stack = [(self._root(s), np.arange(1 << k))]
            while stack:
                n, letters = stack.pop()
                if type(n) is Node:
                    on = (letters >> n.var & 1).astype(bool)
                    stack += ((n.lo, letters[~on]), (n.hi, letters[on]))
                else:
                    nxt[s, letters] = self._state_of(n)
        accepting = np.array(self._accepting, dtype=bool)
        dead = np.array([self.dead(s) for s in range(self.num_states)], dtype=bool)
        return nxt, accepting, dead

    def __repr__(self) -> str:
        return f"DFA({str(self.formula)!r}, props={self.props}, states={self.num_states})"


@lru_cache(maxsize=1024)
def dfa_for(formula: Formula) -> DFA:
    """The shared lazily-built DFA of ``formula`` (``DFA(f)`` calls this).

    LRU-cached, 1024 automata (typically ~0.1 MB each); ``dfa_for.cache_clear()`` frees them.
    """
    return DFA._build(formula)


def accepts_cached(formula: Formula, trace: Sequence[Collection[str]]) -> bool:
    """``accepts`` through the cached DFA: fast when one formula checks many traces."""
    return dfa_for(formula).accepts(trace)
