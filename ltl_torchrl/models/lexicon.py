"""``p(x | z)`` by word alignment: IBM Model 1 between a command's words and the parts of its
formula, fitted by EM across commands (beyond the paper; ``docs/spec.md`` §5.11).

The demonstrations tie formulas that first accept where they end (``F p``, ``G p``, ``G F p``
for a walk to ``p``), but the commands share words: a word that the decided commands align
with ``G > F`` ("repeatedly") breaks the tie where the demonstrations cannot. A formula is a
bag of parts, its tokens and every parent > child pair (``ROOT > G``, ``G > F``,
``F > atom``), and each word is written by one part or by ``NULL``:

    p(x | z) = prod_w 1 / (|parts(z)| + 1) * sum_{e in parts(z) + NULL} t(w | e)

At uniform ``t`` every formula gets the same probability, so the model has no size prior of its
own. :meth:`Lexicon.fit` runs EM with each command's formula unknown among its candidates: the
E-step's posterior is over a command's candidates and over each word's part; the M-step sets
``t`` from the expected counts. It starts from uniform ``t``, so a fit is a function of its
data alone (a resumed run refits it from the saved memory).

>>> from ltl_torchrl.ltl import parse
>>> lex = Lexicon()
>>> words = [["always", "tree"], ["always", "flag"], ["always", "pear", "eventually", "flag"],
...          ["eventually", "house"]]
>>> cands = [["G tree", "F tree"], ["G flag", "F flag"], ["G pear & F flag"],
...          ["F house", "G house"]]
>>> lex.fit(words, [[parse(f) for f in c] for c in cands])
>>> [str(f) for f in lex.best(words, [[parse(f) for f in c] for c in cands])]
['G tree', 'G flag', 'G pear & F flag', 'F house']
"""

from __future__ import annotations

from collections import Counter
from collections.abc import Collection, Hashable, Sequence

import torch

from ltl_torchrl.ltl import Formula

NULL = "<null>"


def parts(f: Formula, parent: str = "ROOT") -> list[str]:
    """The formula's tokens and ``parent>child`` pairs (an atom child is ``atom``), pre-order."""
    out = [f.op, f"{parent}>{'atom' if f.is_atom else f.op}"]
    for child in f.children:
        out += parts(child, f.op)
    return out


class Lexicon:
    """IBM Model 1 ``t(word | part)`` over formula parts (module doc); words are any hashable
    tokens (strings, or the ids of a vocabulary)."""

    def __init__(self, iterations: int = 12, floor: float = 1e-9):
        self.iterations, self.floor = iterations, floor
        self.part_index: dict[str, int] = {NULL: 0}
        self.word_index: dict[Hashable, int] = {}
        self.t = torch.ones(1, 1)  # [parts, words]; uniform until fitted
        self.fitted = False

    def _rows(self, words: Sequence[Sequence[Hashable]], formulas: Sequence[Formula],
              grow: bool) -> tuple[torch.Tensor, torch.Tensor]:
        """``[N, P]`` part ids (0: NULL; an unseen part gets the all-zero last row of ``t``) and
        ``[N, T]`` word ids (unseen words are dropped); both padded with -1."""
        unseen = len(self.part_index)
        for f in formulas if grow else ():
            for e in parts(f):
                self.part_index.setdefault(e, len(self.part_index))
        for x in words if grow else ():
            for w in x:
                self.word_index.setdefault(w, len(self.word_index))
        ps = [[0] + [self.part_index.get(e, unseen) for e in parts(f)] for f in formulas]
        ws = [[self.word_index[w] for w in x if w in self.word_index] for x in words]
        return pad(ps), pad(ws)

    def _terms(self, p: torch.Tensor, w: torch.Tensor) -> tuple[torch.Tensor, torch.Tensor]:
        """``t(w | e)`` for every (row, part, word), ``[N, P, T]`` (0 at pads), and
        ``log p(x | z)`` per row."""
        table = torch.cat([self.t, torch.zeros(1, self.t.shape[1], dtype=self.t.dtype)])
        t = table[p.clamp_min(0)[:, :, None], w.clamp_min(0)[:, None, :]]
        t = torch.where((p >= 0)[:, :, None] & (w >= 0)[:, None, :], t, 0)
        per_word = (t.sum(1) / (p >= 0).sum(1, keepdim=True)).clamp_min(self.floor).log()
        return t, torch.where(w >= 0, per_word, 0.0).sum(1)

    def fit(self, words: Sequence[Sequence[Hashable]],
            candidates: Sequence[Sequence[Formula]]) -> None:
        """EM from uniform ``t``: command ``i`` with words ``words[i]`` means one formula of
        ``candidates[i]`` (commands without candidates are skipped)."""
        self.part_index, self.word_index, self.fitted = {NULL: 0}, {}, True
        group = torch.tensor([i for i, c in enumerate(candidates) for _ in c], dtype=torch.long)
        flat = [f for c in candidates for f in c]
        if not flat:
            self.t = torch.ones(1, 1)
            return
        p, w = self._rows([words[int(i)] for i in group], flat, grow=True)
        num_parts, num_words = len(self.part_index), len(self.word_index)
        self.t = torch.full((num_parts, num_words), 1.0 / num_words, dtype=torch.float64)
        flat_index = p.clamp_min(0)[:, :, None] * num_words + w.clamp_min(0)[:, None, :]
        for _ in range(self.iterations):
            t, logp = self._terms(p, w)
            top = torch.full((len(candidates),), -torch.inf, dtype=logp.dtype)
            top = top.scatter_reduce(0, group, logp, "amax")
            q = (logp - top[group]).exp()
            q = q / torch.zeros_like(top).index_add(0, group, q)[group]  # posterior in a command
            align = q[:, None, None] * t / t.sum(1, keepdim=True).clamp_min(self.floor)
            counts = torch.zeros(num_parts * num_words, dtype=align.dtype)
            counts.index_add_(0, flat_index.reshape(-1), align.reshape(-1))
            counts = counts.view(num_parts, num_words)
            self.t = counts / counts.sum(1, keepdim=True).clamp_min(self.floor)

    @torch.no_grad()
    def log_prob(self, words: Sequence[Sequence[Hashable]], formulas: Sequence[Formula]
                 ) -> torch.Tensor:
        """``[N]`` ``log p(x_i | z_i)``; an unseen part writes no word, unseen words are skipped."""
        if not formulas:
            return torch.zeros(0)
        return self._terms(*self._rows(words, formulas, grow=False))[1].float()

    def best(self, words: Sequence[Sequence[Hashable]],
             candidates: Sequence[Sequence[Formula]]) -> list[Formula]:
        """Each command's most probable candidate."""
        out = []
        for x, c in zip(words, candidates, strict=True):
            out.append(c[int(self.log_prob([x] * len(c), list(c)).argmax())])
        return out


def pad(rows: Sequence[Sequence[int]]) -> torch.Tensor:
    """Ragged int rows as one ``[N, max]`` tensor padded with -1."""
    out = torch.full((len(rows), max((len(r) for r in rows), default=0)), -1, dtype=torch.long)
    for i, r in enumerate(rows):
        out[i, : len(r)] = torch.as_tensor(r, dtype=torch.long)
    return out


def atom_names(words: Sequence[Sequence[Hashable]], touched: Sequence[Collection[str]],
               min_count: int = 3, min_ratio: float = 2.0) -> dict[Hashable, str]:
    """Which atom each word names, from which atoms the demonstrations of the commands that say
    it visit (a word that names no atom is absent).

    A word occurring in ``min_count`` commands or more is a candidate name of the atom ``a``
    that maximises ``r(w, a) = P(a visited | w in x) / P(a visited | w not in x)``, if ``r`` is
    at least ``min_ratio``. It names ``a`` if, in at least half of the commands that say it and
    visit ``a``, no other candidate of ``a`` in the command has a higher ``r``: the object's own
    word explains the visit, and the verbs and adjectives that come with it are explained away.
    A demonstration of "go to the tree or the house" visits one of the two, but "house" names
    the house in every command that says it.

    >>> words = [["tree"], ["tree", "or", "house"], ["house"], ["house"], ["flag"], ["tree"]]
    >>> touched = [{"tree"}, {"tree"}, {"house"}, {"house", "tree"}, {"flag"}, {"tree"}]
    >>> names = atom_names(words, touched, min_count=1)
    >>> dict(sorted(names.items())), named(["go", "to", "the", "tree", "or", "house"], names)
    ({'flag': 'flag', 'house': 'house', 'tree': 'tree'}, ['house', 'tree'])
    """
    n = len(words)
    present = [set(x) for x in words]
    visited = [set(t) for t in touched]
    count: Counter = Counter(w for x in present for w in x)
    visits: Counter = Counter(a for t in visited for a in t)
    both: Counter = Counter((w, a) for x, t in zip(present, visited, strict=True)
                            for w in x for a in t)

    def ratio(w: Hashable, a: str) -> float:
        inside = both[w, a] / count[w]
        outside = (visits[a] - both[w, a] + 1) / (n - count[w] + 1)
        return inside / outside

    candidate: dict[Hashable, tuple[str, float]] = {}
    for w in sorted(count, key=str):
        if count[w] >= min_count and visits:
            a = max(sorted(visits), key=lambda a: ratio(w, a))
            if ratio(w, a) >= min_ratio:
                candidate[w] = (a, ratio(w, a))
    wins: Counter = Counter()
    tries: Counter = Counter()
    for x, t in zip(present, visited, strict=True):
        for a in t:
            rivals = [w for w in x if candidate.get(w, ("",))[0] == a]
            top = max((candidate[w][1] for w in rivals), default=0.0)
            for w in rivals:
                tries[w] += 1
                wins[w] += candidate[w][1] == top
    return {w: a for w, (a, _) in candidate.items() if tries[w] and 2 * wins[w] >= tries[w]}


def named(words: Sequence[Hashable], names: dict[Hashable, str]) -> list[str]:
    """The atoms that ``words`` name (:func:`atom_names`), sorted."""
    return sorted({names[w] for w in words if w in names})
