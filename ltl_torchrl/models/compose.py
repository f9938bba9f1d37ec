"""Clause composition: formulas for a command from the parser's readings of its clauses
(docs/spec.md §5.8 "Clause composition").

A seq2seq parser reads commands like the ones it learned from and fails on longer ones: one
trained on the machine split's commands with at most three connectives, supervised, is Exact on
2 of the 37 longer test commands. A long command, though, is short ones joined by connective
words. Cut at one or two of them, each part is a command the parser reads well, and one of the
joins of the parts' readings by the formula's binary operators is likely to be what the whole
means. The cuts assume only the connective words (``weak.connectives``); the demonstrations
decide which join, if any, the command means.
"""

from __future__ import annotations

import itertools
from collections.abc import Iterator, Sequence, Set

import torch

from ltl_torchrl.data.grammar import tokenize
from ltl_torchrl.ltl import Formula
from ltl_torchrl.models.parser import Parser

JOINS = ("&", "|")  # the binary operators that join clauses
JOIN_WORDS = {"&": "and", "|": "or"}  # how :func:`recombine` says each join


def clause_cuts(words: Sequence[str], connectives: Sequence[str], max_parts: int = 3
                ) -> list[tuple[str, ...]]:
    """Every way to cut ``words`` into 2..``max_parts`` non-empty parts at connective words
    (dropped), each part a string, in order.

    >>> clause_cuts("go to a and b or c".split(), ["and", "or"])
    [('go to a', 'b or c'), ('go to a and b', 'c'), ('go to a', 'b', 'c')]
    """
    cut = [i for i, w in enumerate(words) if w in connectives]
    out = []
    for k in range(1, max_parts):
        for cs in itertools.combinations(cut, k):
            bounds = (-1, *cs, len(words))
            parts = tuple(" ".join(words[a + 1: b]) for a, b in itertools.pairwise(bounds))
            if all(parts):
                out.append(parts)
    return out


def joins(readings: Sequence[Sequence[Formula]], ops: Sequence[str]) -> Iterator[Formula]:
    """Each choice of one reading per part, left-nested with each choice of operators."""
    for choice in itertools.product(*readings):
        for between in itertools.product(ops, repeat=len(choice) - 1):
            f = choice[0]
            for op, g in zip(between, choice[1:], strict=True):
                f = Formula(op, (f, g))
            yield f


def composed(parser: Parser, sentences: Sequence[str], connectives: Sequence[str],
             width: int = 1, max_parts: int = 3, max_size: int | None = None
             ) -> list[list[Formula]]:
    """Per sentence, the distinct joins (:func:`joins`) of the parser's ``width`` best beam
    readings of the parts of each :func:`clause_cuts` cut, of at most ``max_size`` tokens."""
    cuts = [clause_cuts(tokenize(s), connectives, max_parts) for s in sentences]
    spans = sorted({p for cs in cuts for parts in cs for p in parts})
    readings = {s: [f for f, _ in nbest] for s, nbest in
                zip(spans, parser.nbest(spans, width=width, named=False), strict=True)}
    ops = [op for op in JOINS if op in parser.formulas.index]
    out = []
    for cs in cuts:
        found = (f for parts in cs for f in joins([readings[p] for p in parts], ops))
        out.append(list(dict.fromkeys(f for f in found
                                      if max_size is None or f.size <= max_size)))
    return out


def recombine(pairs: Sequence[tuple[str, Formula]], count: int, generator: torch.Generator,
              max_words: int | None = None, max_size: int | None = None,
              avoid: Set[str] = frozenset()) -> list[tuple[str, Formula]]:
    """Up to ``count`` distinct new ``(sentence, formula)`` pairs joined from two of ``pairs``:
    "A and B" means ``(z_A) & (z_B)``, "A or B" ``(z_A) | (z_B)``. B's formula is never itself a
    join, so the new sentence reads left to right as a chain of clauses does; none is in
    ``avoid``, longer than ``max_words`` words or ``max_size`` tokens (the inverse of
    :func:`clause_cuts`: long commands to learn from, made of short ones).

    >>> from ltl_torchrl.ltl import parse
    >>> pairs = [("eventually go to the tree", parse("F tree")),
    ...          ("always hold the pear", parse("G pear"))]
    >>> [(s, str(f)) for s, f in recombine(pairs, 1, torch.Generator().manual_seed(0))]
    [('eventually go to the tree or always hold the pear', 'F tree | G pear')]
    """
    tails = [i for i, (_, f) in enumerate(pairs) if f.op not in JOINS]
    out: dict[str, Formula] = {}
    if len(pairs) < 2 or not tails:
        return []
    for _ in range(20 * max(count, 0)):
        if len(out) == count:
            break
        a = int(torch.randint(len(pairs), (), generator=generator))
        b = tails[int(torch.randint(len(tails), (), generator=generator))]
        op = JOINS[int(torch.randint(len(JOINS), (), generator=generator))]
        sentence = f"{pairs[a][0]} {JOIN_WORDS[op]} {pairs[b][0]}"
        formula = Formula(op, (pairs[a][1], pairs[b][1]))
        if (a == b or sentence in avoid or sentence in out
                or (max_words is not None and len(tokenize(sentence)) > max_words)
                or (max_size is not None and formula.size > max_size)):
            continue
        out[sentence] = formula
    return list(out.items())
