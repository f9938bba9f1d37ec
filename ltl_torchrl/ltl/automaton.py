"""A DFA per formula, determinised lazily from progression: one shared, cached automaton per
formula, so checking many traces (env steps, demos, oracle search) costs a dict lookup a step."""

from __future__ import annotations

from collections import deque
from collections.abc import Collection, Iterable, Sequence
from functools import lru_cache

import numpy as np

from .formula import Formula
from .progression import FALSE_D, TRUE_D, dnf_final, dnf_formula, progress_dnf, to_dnf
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
        self._ids: dict = {}  # DNF -> state, for states after at least one letter
        self._dnfs: list = []
        self._accepting: list[bool] = []
        self._masks: list[int] = []  # bits of the atoms a state's formula still mentions
        self._atoms: list[frozenset[str]] = []
        self._sink: list[bool | None] = []  # acceptance of absorbing true/false states
        self._trans: list[dict[int, int]] = []
        self._explored = False
        self._live: set[int] | None = None
        self._dead_is_false = _positive_without_next(formula)
        self._add(to_dnf(formula), accepting=False, sink=None)
        return self

    # ---- construction ----------------------------------------------------------------
    def _add(self, dnf, accepting: bool, sink: bool | None) -> int:
        state = len(self._dnfs)
        atoms = frozenset().union(*(lit.atoms() for c in dnf for lit in c))
        mask = 0
        for p in atoms:
            mask |= self._bit[p]
        self._dnfs.append(dnf)
        self._accepting.append(accepting)
        self._masks.append(mask)
        self._atoms.append(atoms)
        self._sink.append(sink)
        self._trans.append({})
        return state

    def _successor(self, state: int, key: int) -> int:
        """Compute and cache the transition on ``key`` (a letter already masked for ``state``)."""
        true = [p for p, b in self._bit.items() if key & b]
        nxt_dnf = progress_dnf(self._dnfs[state], true)
        nxt = self._ids.get(nxt_dnf)
        if nxt is None:
            sink = True if nxt_dnf == TRUE_D else (False if nxt_dnf == FALSE_D else None)
            nxt = self._add(nxt_dnf, dnf_final(nxt_dnf), sink)
            self._ids[nxt_dnf] = nxt
            self._live = None
        self._trans[state][key] = nxt
        return nxt

    def explore(self) -> DFA:
        """Discover every reachable state and transition (idempotent); returns ``self``."""
        if self._explored:
            return self
        seen = {0}
        queue = deque([0])
        while queue:
            s = queue.popleft()
            mask = self._masks[s]
            sub = mask
            while True:  # every sub-mask of `mask`: the letters that can matter in state s
                nxt = self._trans[s].get(sub)
                if nxt is None:
                    nxt = self._successor(s, sub)
                if nxt not in seen:
                    seen.add(nxt)
                    queue.append(nxt)
                if sub == 0:
                    break
                sub = (sub - 1) & mask
        self._explored = True
        return self

    # ---- queries ---------------------------------------------------------------------
    @property
    def num_states(self) -> int:
        """States discovered so far (all reachable ones after ``explore``)."""
        return len(self._dnfs)

    def step(self, state: int, letter: int) -> int:
        key = letter & self._masks[state]
        nxt = self._trans[state].get(key)
        if nxt is None:
            nxt = self._successor(state, key)
        return nxt

    def accepting(self, state: int) -> bool:
        return self._accepting[state]

    def dead(self, state: int) -> bool:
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
        for s, row in enumerate(self._trans):
            for t in row.values():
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
        """Propositions whose truth can still change the successor of ``state``."""
        return self._atoms[state]

    # ---- traces ----------------------------------------------------------------------
    def letter(self, props: Iterable[str]) -> int:
        """The letter of a set of true proposition names (unknown names are ignored)."""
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

    def run_letters(self, letters: Iterable[int]) -> list[bool]:
        """Acceptance after each letter."""
        out, s = [], 0
        masks, trans, acc = self._masks, self._trans, self._accepting
        for letter in letters:
            key = letter & masks[s]
            nxt = trans[s].get(key)
            s = self._successor(s, key) if nxt is None else nxt
            out.append(acc[s])
        return out

    def run(self, trace: Iterable[Collection[str]]) -> list[bool]:
        """Acceptance after each step of ``trace`` (sets of true propositions)."""
        return self.run_letters(self.letter(sigma) for sigma in trace)

    def accepts(self, trace: Sequence[Collection[str]]) -> bool:
        """Whether the non-empty ``trace`` satisfies the formula (same answer as ``accepts``)."""
        if len(trace) == 0:
            raise ValueError("LTL_f traces are non-empty")
        s = 0
        bit, masks, trans, sink = self._bit, self._masks, self._trans, self._sink
        for sigma in trace:
            b = 0
            for p in sigma:
                b |= bit.get(p, 0)
            key = b & masks[s]
            nxt = trans[s].get(key)
            s = self._successor(s, key) if nxt is None else nxt
            if sink[s] is not None:
                return sink[s]
        return self._accepting[s]

    def tables(self) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """Dense ``(next [S, 2**k] int32, accepting [S] bool, dead [S] bool)`` for batched use."""
        k = len(self.props)
        if k > 20:
            raise ValueError(f"{k} propositions: a dense table would have 2**{k} columns")
        self.explore()
        letters = np.arange(1 << k)
        nxt = np.empty((self.num_states, 1 << k), dtype=np.int32)
        for s, row in enumerate(self._trans):
            lookup = np.zeros(1 << k, dtype=np.int32)
            for key, t in row.items():
                lookup[key] = t
            nxt[s] = lookup[letters & self._masks[s]]
        accepting = np.array(self._accepting, dtype=bool)
        dead = np.array([self.dead(s) for s in range(self.num_states)], dtype=bool)
        return nxt, accepting, dead

    def __repr__(self) -> str:
        return f"DFA({str(self.formula)!r}, props={self.props}, states={self.num_states})"


@lru_cache(maxsize=4096)
def dfa_for(formula: Formula) -> DFA:
    """The shared lazily-built DFA of ``formula`` (LRU-cached; ``DFA(f)`` calls this)."""
    return DFA._build(formula)


def accepts_cached(formula: Formula, trace: Sequence[Collection[str]]) -> bool:
    """``accepts`` through the cached DFA: fast when one formula checks many traces."""
    return dfa_for(formula).accepts(trace)
