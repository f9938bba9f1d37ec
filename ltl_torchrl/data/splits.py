"""The 70/15/15 split of docs/spec.md §3.3–3.4: by formula, and for the open variant also by
phrasing where the data allow it, per stratum (class and object count)."""

from __future__ import annotations

import random
from collections import Counter
from collections.abc import Sequence

from .io import SPLITS

SPLIT_FRACTIONS = {"train": 0.70, "val": 0.15, "test": 0.15}
SHORTFALL_TOLERANCE = 0.05  # a split may end this much below its size rather than share formulas


def assign_splits(
    formulas: Sequence[str],
    rng: random.Random,
    phrasings: Sequence[tuple] | None = None,
    fractions: dict[str, float] = SPLIT_FRACTIONS,
    strata: Sequence[str] | None = None,
) -> tuple[list[str], dict]:
    """A split name per command: sizes by ``fractions`` (val and test rounded, train the rest),
    with every formula in one split only, unless the sizes force otherwise.

    With ``strata`` (a label per command: ``generate`` uses its class and object count) each
    stratum is split on its own, in sorted order, so every split keeps the strata's
    proportions. Holding phrasings out without strata fills test with the rare, long phrasings
    (docs/weak.md, Ablations: "The open split without strata"). Class and object count are
    properties of the formula, so the formula guarantees below hold across strata too.

    Commands are grouped by formula (and, when ``phrasings`` are given, also by phrasing key:
    the connected components of "shares a formula or a phrasing"). Groups are visited in a
    random order and each goes to the first of test, val that still has room for all of it,
    else to train. If test or val is still short, it is topped up from train: with phrasings,
    with whole formula groups whose phrasings are least shared with the rest of train. A split
    may end up to ``SHORTFALL_TOLERANCE`` (5%) below its size; beyond that (a formula so
    frequent that the split cannot be filled otherwise) part of a formula group is moved, the
    one overlap this function allows (and reports).

    Returns the assignment and a report: distinct test formulas, how many of them also occur in
    train or val, and the same for val against train.
    """
    split = ["train"] * len(formulas)
    groups: dict[str, list[int]] = {}
    for i, label in enumerate(strata if strata is not None else [""] * len(formulas)):
        groups.setdefault(label, []).append(i)
    for label in sorted(groups):
        idx = groups[label]
        part = _assign(
            [formulas[i] for i in idx], rng,
            None if phrasings is None else [phrasings[i] for i in idx], fractions,
        )
        for i, name in zip(idx, part, strict=True):
            split[i] = name
    return split, _overlap_report(formulas, split)


def _assign(formulas, rng, phrasings, fractions) -> list[str]:
    """:func:`assign_splits` within one stratum."""
    n = len(formulas)
    size = {s: int(n * fractions[s] + 0.5) for s in ("val", "test")}
    size["train"] = n - size["val"] - size["test"]
    by_formula: dict[str, list[int]] = {}
    for i, f in enumerate(formulas):
        by_formula.setdefault(f, []).append(i)
    if phrasings is None:
        units = list(by_formula.values())
    else:
        units = _components(formulas, phrasings)
    rng.shuffle(units)
    split = ["train"] * n
    room = {"test": size["test"], "val": size["val"]}
    for unit in units:
        for name in ("test", "val"):
            if len(unit) <= room[name]:
                for i in unit:
                    split[i] = name
                room[name] -= len(unit)
                break
    for name in ("test", "val"):
        if room[name] and phrasings is not None:
            room[name] = _top_up_by_phrasing(name, room[name], split, by_formula, phrasings, rng)
        if room[name] > SHORTFALL_TOLERANCE * size[name]:
            # forced: the formulas left in train come in groups too big for the room, so part
            # of the largest group moves (the overlap this function allows, and reports)
            groups = [[i for i in g if split[i] == "train"] for g in by_formula.values()]
            groups.sort(key=len, reverse=True)
            for group in groups:
                take = group[: room[name]]
                for i in take:
                    split[i] = name
                room[name] -= len(take)
                if not room[name]:
                    break
    return split


def _components(formulas: Sequence[str], phrasings: Sequence[tuple]) -> list[list[int]]:
    """Commands linked by a shared formula or a shared phrasing key (union-find)."""
    parent: dict = {}

    def find(x):
        parent.setdefault(x, x)
        while parent[x] != x:
            parent[x] = parent[parent[x]]
            x = parent[x]
        return x

    for f, p in zip(formulas, phrasings, strict=True):
        parent[find(("f", f))] = find(("p", p))
    groups: dict = {}
    for i, f in enumerate(formulas):
        groups.setdefault(find(("f", f)), []).append(i)
    return list(groups.values())


def _top_up_by_phrasing(name, room, split, by_formula, phrasings, rng) -> int:
    """Move whole formula groups from train to ``name``, greedily: each step moves the group
    that fits and adds the fewest ``name`` commands whose phrasing is still in train (net of
    the ``name`` commands whose phrasing it takes out of train); ties at random."""
    train = Counter(phrasings[i] for i in range(len(split)) if split[i] == "train")
    held = Counter(phrasings[i] for i in range(len(split)) if split[i] == name)
    groups = [g for g in by_formula.values() if all(split[i] == "train" for i in g)]
    order = {id(g): rng.random() for g in groups}
    while room and groups:
        best, best_cost = None, None
        for g in groups:
            if len(g) > room:
                continue
            own = Counter(phrasings[i] for i in g)
            cost = 0
            for p, k in own.items():
                if train[p] > k:
                    cost += k  # these commands' phrasing stays in train
                else:
                    cost -= held[p]  # p leaves train: the held commands with p become unseen
            key = (cost, order[id(g)])
            if best_cost is None or key < best_cost:
                best, best_cost = g, key
        if best is None:
            break
        groups.remove(best)
        for i in best:
            split[i] = name
            train[phrasings[i]] -= 1
            held[phrasings[i]] += 1
        room -= len(best)
    return room


def _overlap_report(formulas: Sequence[str], split: Sequence[str]) -> dict:
    sets = {s: {f for f, a in zip(formulas, split, strict=True) if a == s} for s in SPLITS}
    return {
        "test_formulas": len(sets["test"]),
        "test_formulas_in_train_or_val": len(sets["test"] & (sets["train"] | sets["val"])),
        "val_formulas": len(sets["val"]),
        "val_formulas_in_train": len(sets["val"] & sets["train"]),
        "train_formulas": len(sets["train"]),
    }
