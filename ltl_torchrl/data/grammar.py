"""One synchronous-CFG engine: (sentence, LTL_f formula, class) triples from grammar data.

A grammar is text (see ``grammars/machine.py``), one production a line::

    Lhs -> words and <Nonterminals> => formula template over the children {0} {1} ...
        | another right-hand side / a variant sharing the formula => ...

``/`` separates right-hand sides that share one formula; an omitted formula is ``{0}`` when
the production has children and empty otherwise (fillers such as determiners).  A production
whose formula contains ``!`` sits behind the negation switch, as does every production that
needs one.  Derivations are sampled top-down from a ``random.Random``:

- the start symbol's alternatives (``S -> <Safety>``, ...) are the classes, drawn with
  ``class_weights`` (default: the paper's counts for 1,000 commands, ``PAPER_CLASS_COUNTS``),
  because the paper's class mix is not uniform (its filters by formula length and by
  demonstrability thinned obligation and reactivity);
- every other choice is uniform over the allowed productions (or weighted by ``weights``, a
  factor per child nonterminal, which the everyday grammar uses to make sequencing and until
  common), except that a recursive
  production (one that can re-derive its own left-hand side) is excluded at depth
  ``>= max_depth`` (the start symbol is depth 0; the default, 2, lets a class combine once,
  ``Safety and Safety``, and lands near the paper's 17.7 ± 8.4 words a sentence);
- ``fresh`` nonterminals (the objects) are drawn without replacement within a sentence while
  unused alternatives remain, as the released generator does, so a sentence rarely names one
  object twice (``hold the apple and take the apple``).

Sentences are lower-case words with commas attached to the preceding word, as the paper
prints them; ``tokenize`` makes each comma its own token.
"""

from __future__ import annotations

import random
import re
from dataclasses import dataclass
from functools import cache
from importlib import import_module

from ltl_torchrl.ltl import PAPER_CLASS_COUNTS, parse

DEFAULT_MAX_DEPTH = 2  # S is depth 0: a class combines once (Safety and Safety), its parts do not

_TOKEN = re.compile(r"[a-z0-9]+(?:['-][a-z0-9]+)*|,")


def tokenize(sentence: str) -> list[str]:
    """Lower-case word tokens; each comma is a token of its own, other punctuation is dropped.

    >>> tokenize("At all times, possess the pear.")
    ['at', 'all', 'times', ',', 'possess', 'the', 'pear']
    """
    return _TOKEN.findall(sentence.lower())


@dataclass(frozen=True)
class Production:
    """``lhs -> rhs => formula``: rhs mixes words and ``<Nonterminal>``s; ``{i}`` is child i."""

    lhs: str
    rhs: tuple[str, ...]
    formula: str

    @property
    def key(self) -> str:
        return f"{self.lhs} -> {' '.join(self.rhs)}"

    @property
    def children(self) -> tuple[str, ...]:
        return tuple(s[1:-1] for s in self.rhs if s.startswith("<"))

    @property
    def negation(self) -> bool:
        return "!" in self.formula


@dataclass(frozen=True)
class Sample:
    """A sentence, its canonical formula (``str(ltl.parse(...))``), class and derivation.

    ``derivation`` lists the production keys in pre-order (a leftmost derivation);
    ``phrasing`` keeps the grammar's phrasal (template-level) ones, see ``phrasing_key``.
    """

    sentence: str
    formula: str
    cls: str
    phrasing: tuple[str, ...]
    derivation: tuple[str, ...]


def _parse_rules(text: str) -> list[Production]:
    """Read the rule text: ``#`` comments; a line starting with ``/`` continues the one above."""
    logical: list[str] = []
    for raw in text.splitlines():
        line = raw.split("#")[0].strip()
        if line.startswith("/") and logical:
            logical[-1] += " " + line
        elif line:
            logical.append(line)
    prods, lhs = [], None
    for line in logical:
        if line.startswith("|"):
            body = line[1:]
        else:
            lhs, sep, body = (s.strip() for s in line.partition("->"))
            if not sep:
                raise ValueError(f"expected 'Lhs -> ...' or '| ...': {line!r}")
        alts, _, formula = body.partition("=>")
        for alt in alts.split("/"):
            rhs = tuple(alt.split())
            if lhs is None or not rhs:
                raise ValueError(f"empty production in {line!r}")
            default = "{0}" if any(w.startswith("<") for w in rhs) else ""
            prods.append(Production(lhs, rhs, formula.strip() or default))
    return prods


class Grammar:
    """A synchronous CFG over sentences and LTL_f formulas, with sampling and parsing.

    >>> from ltl_torchrl.data.grammar import MACHINE_GRAMMAR
    >>> s = MACHINE_GRAMMAR.sample(random.Random(0), cls="recurrence")
    >>> s.cls, s.formula.startswith("G F")
    ('recurrence', True)
    """

    def __init__(
        self,
        rules: str,
        *,
        start: str = "S",
        fresh: tuple[str, ...] = (),
        phrasal: tuple[str, ...] = (),
        weights: dict[str, float] | None = None,
        negation_class_weights: dict[str, float] | None = None,
    ):
        self.start = start
        self._weights = dict(weights or {})
        self._negation_class_weights = negation_class_weights
        self._prods = _parse_rules(rules)
        self._fresh, self._phrasal = frozenset(fresh), frozenset(phrasal)
        by_lhs: dict[str, list[Production]] = {}
        for p in self._prods:
            by_lhs.setdefault(p.lhs, []).append(p)
        for p in self._prods:
            missing = [c for c in p.children if c not in by_lhs]
            bad = [w for w in p.rhs if not w.startswith("<") and tokenize(w) != [w]]
            if missing or bad:
                raise ValueError(f"{p.key}: undefined {missing} or non-token words {bad}")
        reach = {a: {c for p in ps for c in p.children} for a, ps in by_lhs.items()}
        changed = True
        while changed:  # transitive closure of "derives a sentential form containing"
            changed = False
            for rs in reach.values():
                new = set().union(*(reach[b] for b in rs)) - rs
                if new:
                    rs |= new
                    changed = True
        self._recursive = {
            p.key for p in self._prods if any(c == p.lhs or p.lhs in reach[c] for c in p.children)
        }
        self._allowed = {neg: self._allowed_productions(neg) for neg in (False, True)}
        if dead := set(by_lhs) - set(self._allowed[True]):
            raise ValueError(f"nonterminals that derive no sentence: {sorted(dead)}")
        for neg, allowed in self._allowed.items():
            for a, ps in allowed.items():
                if not any(p.key not in self._recursive for p in ps):
                    raise ValueError(f"{a} has no non-recursive production (negation={neg})")

    def _allowed_productions(self, negation: bool) -> dict[str, tuple[Production, ...]]:
        """Productions usable under the switch: not negating, and every child derivable."""
        ok: set[str] = set()  # nonterminals with a usable production so far
        changed = True
        while changed:
            changed = False
            for p in self._prods:
                if p.lhs not in ok and (negation or not p.negation) and ok.issuperset(p.children):
                    ok.add(p.lhs)
                    changed = True
        out: dict[str, tuple[Production, ...]] = {}
        for p in self._prods:
            if (negation or not p.negation) and ok.issuperset(p.children):
                out[p.lhs] = out.get(p.lhs, ()) + (p,)
        return out

    # ---- inspection ------------------------------------------------------------------
    def productions(self, negation: bool = False) -> tuple[Production, ...]:
        """Every production usable with the negation switch as given, in rule order."""
        return tuple(p for ps in self._allowed[negation].values() for p in ps)

    def lexicon(self, negation: bool = False) -> list[str]:
        """Sorted distinct tokens of all usable terminals (commas included)."""
        return sorted({w for p in self.productions(negation) for w in p.rhs if w[0] != "<"})

    def phrasing_key(self, derivation) -> tuple[str, ...]:
        """The phrasal (template-level) production keys of a derivation, in order.

        Lexical choices (objects, verbs, determiners) are left out, so sentences that differ
        only in words share a key; a builder can hold whole keys, or single templates (the
        tuple's elements), out of training.
        """
        return tuple(k for k in derivation if k.split(" -> ")[0] in self._phrasal)

    def weight(self, production: Production) -> float:
        """The sampling weight of ``production`` among its alternatives: the product of its
        children's ``weights`` (1 for the unlisted; uniform draws keep their random stream)."""
        w = 1.0
        for c in production.children:
            w *= self._weights.get(c, 1.0)
        return w

    # ---- sampling --------------------------------------------------------------------
    def sample(
        self,
        rng: random.Random,
        cls: str | None = None,
        negation: bool = False,
        max_depth: int = DEFAULT_MAX_DEPTH,
        class_weights: dict[str, float] | None = None,
    ) -> Sample:
        """Draw one derivation (of class ``cls`` if given) and realise it. The classes are
        drawn by ``class_weights``, else (with ``negation``) the grammar's
        ``negation_class_weights``, else the paper's counts."""
        default = (negation and self._negation_class_weights) or PAPER_CLASS_COUNTS
        weights = {cls: 1.0} if cls is not None else (class_weights or default)
        tops = [
            p
            for p in self._allowed[negation][self.start]
            if weights.get(p.children[0].lower(), 0) > 0
        ]
        if not tops:
            raise ValueError(f"no start production for class {cls!r} / weights {weights}")
        top = rng.choices(tops, [weights[p.children[0].lower()] for p in tops])[0]
        used: set[str] = set()
        tree = (top, [self._expand(top.children[0], 1, rng, negation, max_depth, used)])
        words, formula, keys = self._realise(tree)
        return Sample(
            sentence=" ".join(words).replace(" ,", ","),
            formula=str(parse(formula)),
            cls=top.children[0].lower(),
            phrasing=self.phrasing_key(keys),
            derivation=tuple(keys),
        )

    def _expand(self, sym, depth, rng, negation, max_depth, used):
        """Sample a derivation tree ``(production, [subtrees])`` for ``sym``."""
        options = self._allowed[negation][sym]
        if depth >= max_depth:
            options = [p for p in options if p.key not in self._recursive]
        if sym in self._fresh:
            options = [p for p in options if p.key not in used] or options
        w = [self.weight(p) for p in options]
        prod = rng.choices(options, w)[0] if any(x != 1.0 for x in w) else rng.choice(options)
        if sym in self._fresh:
            used.add(prod.key)
        kids = [self._expand(c, depth + 1, rng, negation, max_depth, used) for c in prod.children]
        return prod, kids

    def _realise(self, tree) -> tuple[list[str], str, list[str]]:
        """Words, (unnormalised) formula text and pre-order production keys of a tree."""
        prod, kids = tree
        parts = [self._realise(k) for k in kids]
        words, it = [], iter(parts)
        for s in prod.rhs:
            words.extend(next(it)[0] if s.startswith("<") else [s])
        keys = [prod.key] + [k for part in parts for k in part[2]]
        return words, prod.formula.format(*(part[1] for part in parts)), keys

    # ---- parsing ---------------------------------------------------------------------
    def interpret(self, sentence: str, negation: bool = False) -> set[tuple[str, str]]:
        """Every ``(canonical formula, class)`` reading of ``sentence`` (exhaustive chart parse).

        More than one reading means the sentence is ambiguous under the grammar.
        """
        toks = tuple(tokenize(sentence))
        allowed = self._allowed[negation]
        first = {a: {p.rhs[0] for p in ps} for a, ps in allowed.items()}

        def starts(sym: str, i: int) -> bool:
            todo, seen = [sym], set()
            while todo:  # can sym's yield begin with toks[i]?
                for s in first[todo.pop()]:
                    if s == toks[i]:
                        return True
                    if s.startswith("<") and s not in seen:
                        seen.add(s)
                        todo.append(s[1:-1])
            return False

        @cache
        def spans(sym: str, i: int, j: int) -> frozenset[str]:
            """Formulas that ``sym`` derives over ``toks[i:j]``."""
            if not starts(sym, i):
                return frozenset()
            return frozenset(
                p.formula.format(*kids) for p in allowed[sym] for kids in fill(p.rhs, 0, i, j)
            )

        def fill(rhs, k, i, j):
            """Child-formula tuples matching ``rhs[k:]`` against ``toks[i:j]``."""
            if k == len(rhs) or i == j:
                if k == len(rhs) and i == j:
                    yield ()
                return
            s = rhs[k]
            if not s.startswith("<"):
                if toks[i] == s:
                    yield from fill(rhs, k + 1, i + 1, j)
                return
            for e in range(i + 1, j - (len(rhs) - k - 1) + 1):  # each later symbol needs a token
                here = spans(s[1:-1], i, e)
                if here:
                    rest = list(fill(rhs, k + 1, e, j))
                    yield from ((f, *r) for f in here for r in rest)

        if not toks:
            return set()
        return {
            (str(parse(f)), p.children[0].lower())
            for p in allowed[self.start]
            for f in spans(p.children[0], 0, len(toks))
        }


@cache
def load_grammar(name: str) -> Grammar:
    """The named grammar: ``"machine"`` (paper Appendix A), ``"open"`` (open lexicon) or
    ``"everyday"`` (the open one with sequencing and until made common)."""
    mod = import_module(f"ltl_torchrl.data.grammars.{name}")
    return Grammar(mod.RULES, fresh=mod.FRESH, phrasal=mod.PHRASAL,
                   weights=getattr(mod, "WEIGHTS", None),
                   negation_class_weights=getattr(mod, "NEGATION_CLASS_WEIGHTS", None))


MACHINE_GRAMMAR = load_grammar("machine")
OPEN_GRAMMAR = load_grammar("open")
