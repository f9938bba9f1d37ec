"""Words only the test split says (the everyday variant, docs/spec.md §3.7).

A table maps each *kept* word to its *test-only* synonyms. Training and validation sentences
have every test-only word replaced by its kept word (some are the grammar's own synonyms);
test sentences have every kept word replaced by one of its test-only synonyms, drawn from the
dataset's generator. The formula never changes: a word and its synonyms name the same object or
operator wherever the grammar uses them.

>>> import random
>>> table = {"house": ("cottage", "bungalow"), "always": ("eternally",)}
>>> substitute("always be near the house", table, random.Random(0))
('eternally be near the bungalow', ['bungalow', 'eternally'])
>>> scrub("go to the cottage, then rest", table)
'go to the house, then rest'
"""

from __future__ import annotations

import dataclasses
import random
from collections.abc import Callable, Mapping, Sequence

from .grammar import tokenize
from .io import SPLITS, Command

Table = Mapping[str, Sequence[str]]


def _map_words(sentence: str, fn: Callable[[str], str]) -> str:
    """``sentence`` with ``fn`` applied to each space-separated word, a trailing comma kept."""
    out = []
    for piece in sentence.split(" "):
        word, comma = (piece[:-1], ",") if piece.endswith(",") else (piece, "")
        out.append(fn(word) + comma)
    return " ".join(out)


def kept_words(table: Table) -> dict[str, str]:
    """Test-only word -> its kept word; a test-only word with two kept words is an error."""
    back: dict[str, str] = {}
    for kept, synonyms in table.items():
        for s in synonyms:
            if back.setdefault(s, kept) != kept or s in table:
                raise ValueError(f"held-out word {s!r}: kept as {back[s]!r} and {kept!r}")
    return back


def scrub(sentence: str, table: Table) -> str:
    """``sentence`` with every test-only word replaced by its kept word."""
    back = kept_words(table)
    return _map_words(sentence, lambda w: back.get(w, w))


def substitute(sentence: str, table: Table, rng: random.Random) -> tuple[str, list[str]]:
    """``sentence`` with every kept word replaced by a test-only synonym drawn from ``rng``,
    and the sorted synonyms it now says."""
    used: set[str] = set()

    def swap(word: str) -> str:
        if word not in table:
            return word
        new = rng.choice(tuple(table[word]))
        used.add(new)
        return new

    return _map_words(sentence, swap), sorted(used)


def hold_out_words(
    splits: dict[str, list[Command]], table: Table, rng: random.Random
) -> tuple[dict[str, list[Command]], dict]:
    """Scrub train and val, substitute test; the splits and a report for ``stats.json``.

    The report says which words are held out and counts, after the rewrite, how often a
    training or validation sentence says one (always 0) and how many test sentences do.
    """
    out = {}
    for name in SPLITS:
        commands = splits[name]
        if name == "test":
            out[name] = [dataclasses.replace(c, sentence=substitute(c.sentence, table, rng)[0])
                         for c in commands]
        else:
            out[name] = [dataclasses.replace(c, sentence=scrub(c.sentence, table))
                         for c in commands]
    held = set(kept_words(table))
    says = {name: sum(1 for c in out[name] if held & set(tokenize(c.sentence))) for name in SPLITS}
    report = {
        "words": sorted(held),
        "train_sentences_saying_one": says["train"],
        "val_sentences_saying_one": says["val"],
        "test_sentences_saying_one": says["test"],
        "test_sentences": len(out["test"]),
    }
    return out, report
