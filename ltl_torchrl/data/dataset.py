"""The machine-generated dataset of docs/spec.md §3: commands from a grammar, demonstrations from
the oracle, rejection sampling of maps, a split by formula, and the dataset's statistics.

Generation (:func:`generate`), from one seed (a ``random.Random`` for commands and splits, and
two ``torch.Generator`` derived from it for maps and for the oracle's tie-breaking):

1. Sample ``num_commands`` distinct sentences with their formulas from the grammar (``machine``:
   paper Appendix A; ``open``: the open-lexicon paraphrase grammar; ``everyday``: the open one
   with sequencing and until common, and words that only test sentences say).
2. For every command, draw maps by the docs/spec.md §2.5 rules with the formula's objects
   required, and ask the oracle for the shortest demonstration of the *grounded* formula. A map
   is redrawn when there is none within the horizon or when the formula already holds at step
   0. A command without ``demos`` demonstrations after ``max_tries`` maps is replaced by a new
   sample (counted in the stats). All pending commands are searched together, in rounds.
3. Split 70/15/15 by command, grouping commands by formula so that no test formula occurs in
   train or val (and, for the open variant, grouping by phrasing too where the data allow it,
   split per class and object count so that each split keeps their mix).

Examples:
    >>> ds = generate(num_commands=6, demos=2, seed=0)
    >>> {s: len(cs) for s, cs in ds.splits.items()}
    {'train': 4, 'val': 1, 'test': 1}
    >>> c = ds.splits["train"][0]
    >>> len(c.demos), len(c.demos[0].trace) == len(c.demos[0].actions) + 1
    (2, True)
"""

from __future__ import annotations

import os
import random
import statistics
from collections import Counter
from collections.abc import Sequence
from dataclasses import dataclass, field

import torch
from tqdm.auto import tqdm

from ltl_torchrl.envs import world as W
from ltl_torchrl.envs.layout import sample_layout
from ltl_torchrl.envs.maps import layout_to_maps
from ltl_torchrl.ltl import BASE_ATOMS, CLASSES, PAPER_CLASS_COUNTS, accepts_cached, ground, parse

from .grammar import load_grammar, tokenize
from .grammars.everyday import HELD_OUT
from .heldout_words import hold_out_words
from .io import SPLITS, Command, Demo, write_commands, write_json
from .oracle import solve_batch
from .product import TransitionCache
from .splits import assign_splits

VARIANTS = ("machine", "open", "everyday")
DEFAULT_MAX_TRIES = 30  # maps drawn for one command before it is replaced
PAPER_STATS = {  # paper §5 / Table 1, the 1,000 machine-generated commands
    "num_commands": 1000,
    "classes": dict(PAPER_CLASS_COUNTS),
    "words_mean": 17.7,
    "words_sd": 8.4,
    "lexicon_size": 44,
}


@dataclass
class Dataset:
    """Generated splits (``train``/``val``/``test`` lists of :class:`Command`) and statistics;
    with disjoint phrasings also each command's phrasing key by id (not saved to the files)."""

    splits: dict[str, list[Command]]
    stats: dict = field(default_factory=dict)
    phrasings: dict[str, tuple[str, ...]] = field(default_factory=dict)

    def save(self, directory: str | os.PathLike) -> None:
        """Write ``{train,val,test}.jsonl`` and ``stats.json`` (byte-identical per seed)."""
        os.makedirs(directory, exist_ok=True)
        for split in SPLITS:
            write_commands(os.path.join(directory, f"{split}.jsonl"), self.splits[split])
        write_json(os.path.join(directory, "stats.json"), self.stats)


@dataclass
class _Slot:
    sample: object  # grammar.Sample
    formula: object  # grounded Formula
    required: list[bool]
    demos: list[Demo] = field(default_factory=list)
    tries: int = 0


def generate(
    num_commands: int = 1000,
    demos: int = 3,
    variant: str = "machine",
    seed: int = 0,
    *,
    max_tries: int = DEFAULT_MAX_TRIES,
    horizon: int = W.HORIZON,
    negation: bool = False,
    disjoint_phrasings: bool | None = None,
    progress: bool = False,
) -> Dataset:
    """Generate the dataset (see the module docstring); deterministic given ``seed``.

    Args:
        num_commands: commands in the dataset (paper: 1,000).
        demos: environments with a demonstration per command (paper: 3).
        variant: ``"machine"``, ``"open"`` or ``"everyday"`` grammar; ``everyday`` also holds
            words out of training (:mod:`ltl_torchrl.data.heldout_words`).
        seed: the one seed of every random choice.
        max_tries: maps drawn for a command before it is replaced by a new sample.
        horizon: longest demonstration (docs/spec.md §2.7: 20 steps).
        negation: enable the grammar's negation productions.
        disjoint_phrasings: also keep test phrasings out of training where possible, splitting
            per class and object count (default: for the open variant only).
        progress: show a tqdm bar over completed commands.
    """
    if variant not in VARIANTS:
        raise ValueError(f"unknown variant {variant!r} (known: {', '.join(VARIANTS)})")
    if num_commands < 1 or demos < 1 or max_tries < demos:
        raise ValueError("need num_commands >= 1, demos >= 1 and max_tries >= demos")
    grammar = load_grammar(variant)
    rng = random.Random(seed)
    map_gen = torch.Generator().manual_seed(rng.getrandbits(62))
    oracle_gen = torch.Generator().manual_seed(rng.getrandbits(62))
    counts = Counter()
    resampled = Counter()
    seen: set[str] = set()

    def draw() -> _Slot:
        for _ in range(1000 * num_commands):
            s = grammar.sample(rng, negation=negation)
            if s.sentence not in seen:
                seen.add(s.sentence)
                f = parse(s.formula)
                return _Slot(s, ground(f), [a in f.atoms() for a in BASE_ATOMS])
            counts["duplicate_sentences_redrawn"] += 1
        raise RuntimeError(f"the {variant} grammar yields too few distinct sentences")

    slots = [draw() for _ in range(num_commands)]
    budget = 20 * num_commands + 100  # replacements allowed before giving up
    bar = tqdm(total=num_commands, desc=f"{variant} commands", unit="cmd", disable=not progress)
    pending = list(range(num_commands))
    rounds = 0
    cache = TransitionCache()  # transitions learnt in one round serve the next ones
    while pending:
        rounds += 1
        rows = [i for i in pending for _ in range(demos - len(slots[i].demos))]
        required = torch.tensor([slots[i].required for i in rows], dtype=torch.bool)
        layout = sample_layout(len(rows), map_gen, required=required)
        found = solve_batch(
            [slots[i].formula for i in rows], layout, oracle_gen, horizon, cache=cache
        )
        maps = layout_to_maps(*layout)
        counts["maps_drawn"] += len(rows)
        for i, m, sol in zip(rows, maps, found, strict=True):
            slot = slots[i]
            slot.tries += 1
            if sol is None:
                counts["maps_without_demonstration"] += 1
            elif sol.at_start:
                counts["maps_satisfied_at_start"] += 1
            elif len(slot.demos) < demos:
                if not accepts_cached(slot.formula, sol.trace):  # the oracle's own guarantee
                    raise AssertionError(f"oracle trace rejected for {slot.sample.formula}")
                slot.demos.append(Demo(m, tuple(sol.actions), tuple(map(tuple, sol.trace))))
        still = []
        for i in pending:
            slot = slots[i]
            if len(slot.demos) == demos:
                bar.update(1)
            elif slot.tries + (demos - len(slot.demos)) > max_tries:
                resampled[slot.sample.cls] += 1
                if sum(resampled.values()) > budget:
                    raise RuntimeError(
                        f"{budget} commands could not get {demos} demonstrations in {max_tries} "
                        "maps each; the grammar's formulas are not demonstrable"
                    )
                slots[i] = draw()
                still.append(i)
            else:
                still.append(i)
        pending = still
    bar.close()

    commands = [
        Command(
            id=f"{variant}-{i:04d}",
            sentence=s.sample.sentence,
            demos=tuple(s.demos),
            formula=s.sample.formula,
            cls=s.sample.cls,
        )
        for i, s in enumerate(slots)
    ]
    if disjoint_phrasings is None:
        disjoint_phrasings = variant == "open"
    phrasings = strata = None
    if disjoint_phrasings:  # split per class and object count, so that no split is skewed
        phrasings = [s.sample.phrasing for s in slots]
        strata = [f"{s.sample.cls}/{sum(s.required)}" for s in slots]
    assignment, split_report = assign_splits(
        [c.formula for c in commands], rng, phrasings, strata=strata
    )
    splits = {
        name: [c for c, a in zip(commands, assignment, strict=True) if a == name] for name in SPLITS
    }
    held_out = None
    if variant == "everyday":
        splits, held_out = hold_out_words(splits, HELD_OUT, rng)

    stats = {
        "seed": seed,
        "variant": variant,
        "negation": negation,
        "demos_per_command": demos,
        "horizon": horizon,
        "max_tries": max_tries,
        **dataset_stats(splits),
        "split_overlap": split_report,
        "rejection": {
            "rounds": rounds,
            "maps_drawn": counts["maps_drawn"],
            "maps_without_demonstration": counts["maps_without_demonstration"],
            "maps_satisfied_at_start": counts["maps_satisfied_at_start"],
            "duplicate_sentences_redrawn": counts["duplicate_sentences_redrawn"],
            "commands_resampled": sum(resampled.values()),
            "commands_resampled_by_class": {c: resampled[c] for c in CLASSES},
        },
    }
    if held_out is not None:
        stats["held_out_words"] = held_out
    if phrasings is not None:
        test_keys = {p for p, a in zip(phrasings, assignment, strict=True) if a == "test"}
        train_keys = {p for p, a in zip(phrasings, assignment, strict=True) if a == "train"}
        stats["split_overlap"]["test_phrasings"] = len(test_keys)
        stats["split_overlap"]["test_phrasings_in_train"] = len(test_keys & train_keys)
    keys = {} if phrasings is None else {c.id: p for c, p in zip(commands, phrasings, strict=True)}
    return Dataset(splits, stats, keys)


# ---- statistics ------------------------------------------------------------------------------


def dataset_stats(splits: dict[str, list[Command]]) -> dict:
    """The paper's dataset table for ``splits`` (and a little more), as plain JSON data.

    Words are ``grammar.tokenize`` tokens without commas; ``lexicon_size`` counts their types;
    ``lexicon_size_paper_style`` counts as the released code did (types of space-separated
    pieces, so ``times,`` is a word, plus the 4 special tokens ``<unk> <pad> <s> </s>``).
    """
    commands = [c for s in SPLITS for c in splits.get(s, [])]
    words = [[t for t in tokenize(c.sentence) if t != ","] for c in commands]
    lengths = [len(w) for w in words]
    demo_lengths = [len(d.actions) for c in commands for d in c.demos]
    classes = Counter(c.cls for c in commands)
    return {
        "num_commands": len(commands),
        "num_demos": len(demo_lengths),
        "splits": {s: len(splits.get(s, [])) for s in SPLITS},
        "classes": {c: classes[c] for c in CLASSES}
        | ({"none": classes[None]} if classes[None] else {}),
        "classes_by_split": {
            s: {c: sum(1 for x in splits.get(s, []) if x.cls == c) for c in CLASSES} for s in SPLITS
        },
        "words_per_sentence": _mean_sd(lengths),
        "lexicon_size": len({t for w in words for t in w}),
        "lexicon_size_paper_style": len({t for c in commands for t in c.sentence.split()}) + 4,
        "distinct_formulas": len({c.formula for c in commands if c.formula is not None}),
        "demo_length": _mean_sd(demo_lengths) | {"max": max(demo_lengths, default=0)},
    }


def _mean_sd(values: Sequence[float]) -> dict:
    mean = statistics.fmean(values) if values else 0.0
    sd = statistics.stdev(values) if len(values) > 1 else 0.0
    return {"mean": round(mean, 4), "sd": round(sd, 4)}


def stats_table(stats: dict) -> str:
    """The paper's dataset table (markdown), ours beside the paper's (paper: 1,000 commands)."""
    rows = [("| | ours | paper |"), ("|---|---:|---:|")]
    rows.append(f"| commands | {stats['num_commands']:,} | {PAPER_STATS['num_commands']:,} |")
    for c in ("guarantee", "safety", "recurrence", "persistence", "obligation", "reactivity"):
        rows.append(f"| {c} | {stats['classes'].get(c, 0)} | {PAPER_STATS['classes'][c]} |")
    w = stats["words_per_sentence"]
    rows.append(
        f"| words / sentence | {w['mean']:.1f} ± {w['sd']:.1f} | "
        f"{PAPER_STATS['words_mean']} ± {PAPER_STATS['words_sd']} |"
    )
    rows.append(
        f"| lexicon (word types; paper-style count) | {stats['lexicon_size']} "
        f"({stats['lexicon_size_paper_style']}) | {PAPER_STATS['lexicon_size']} |"
    )
    sp = stats["splits"]
    rows.append(
        f"| train / val / test | {sp['train']} / {sp['val']} / {sp['test']} | 700 / 150 / 150 |"
    )
    return "\n".join(rows)
