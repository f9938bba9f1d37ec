"""More (sentence, formula) pairs from a dataset's own grammar, for supervised training
(docs/spec.md §3.8): fresh template paraphrases, none with a formula of the held-out splits,
none with a held-out phrasing where the split holds phrasings out (the open variant) and, for
the everyday variant, none saying a word only the test split says.

>>> pairs = grammar_pairs("machine", 3, seed=0, exclude={"F apple"})
>>> len(pairs), all(c.formula != "F apple" and not c.demos for c in pairs)
(3, True)
"""

from __future__ import annotations

import random
from collections.abc import Collection, Sequence

from ltl_torchrl.ltl import canonical, parse

from .dataset import generate
from .grammar import load_grammar
from .grammars.everyday import HELD_OUT
from .heldout_words import scrub
from .io import Command


def held_phrasings(stats: dict, held: Sequence[Command]) -> set[tuple[str, ...]]:
    """The phrasing keys of the ``held`` commands where the dataset of ``stats``
    (``stats.json``) holds phrasings out of training (else none). The keys are not saved, so
    the dataset is generated again from its seed; ``ValueError`` if it does not match."""
    if not stats.get("split_overlap", {}).get("test_phrasings"):
        return set()
    ds = generate(sum(stats["splits"].values()), stats["demos_per_command"], stats["variant"],
                  stats["seed"], max_tries=stats["max_tries"], horizon=stats["horizon"],
                  negation=stats["negation"])
    again = {c.id: c.sentence for split in ds.splits.values() for c in split}
    if any(again.get(c.id) != c.sentence for c in held):
        raise ValueError("the dataset does not match a generation from its stats.json: its "
                         "held-out phrasings cannot be recovered")
    return {ds.phrasings[c.id] for c in held}


def grammar_pairs(variant: str, n: int, seed: int, exclude: Collection[str] = (),
                  seen: Collection[str] = (), negation: bool = False,
                  max_size: int | None = None,
                  phrasings: Collection[tuple[str, ...]] = ()) -> list[Command]:
    """``n`` commands without demonstrations sampled from the ``variant`` grammar (one
    ``random.Random(seed)``): formulas of at most ``max_size`` tokens, none equal to one of
    ``exclude`` (the validation and test formulas) up to the order and nesting of ``&``/``|``
    operands (:func:`~ltl_torchrl.ltl.canonical`), sentences distinct and not in ``seen``
    (the training sentences), phrasing keys not in ``phrasings`` (:func:`held_phrasings`);
    everyday sentences are scrubbed of the test-only words, as its training split is."""
    grammar, rng = load_grammar(variant), random.Random(seed)
    exclude = {canonical(parse(f)) for f in exclude}
    sentences, phrasings = set(seen), set(phrasings)
    out: list[Command] = []
    for _ in range(1000 * n):
        if len(out) == n:
            return out
        s = grammar.sample(rng, negation=negation)
        sentence = scrub(s.sentence, HELD_OUT) if variant == "everyday" else s.sentence
        formula = parse(s.formula)
        if (sentence in sentences or canonical(formula) in exclude or s.phrasing in phrasings
                or (max_size is not None and formula.size > max_size)):
            continue
        sentences.add(sentence)
        out.append(Command(f"{variant}-paraphrase-{len(out):05d}", sentence, (), s.formula,
                           s.cls))
    if len(out) < n:
        raise ValueError(f"the {variant} grammar gave {len(out)} of {n} new pairs")
    return out
