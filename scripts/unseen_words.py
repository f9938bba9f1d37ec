"""How a parser reads words it never saw: each test sentence with one word replaced by a synonym
no training sentence has (``SYNONYMS``), parsed as ``eval parser`` parses (beam 10). Per
replaced word: the rate at which the parse is unchanged (``ltl.equivalent`` to the parse of
the original sentence) and Exact against the gold formula (docs/parser.md, "Words never seen
in training").

    python scripts/unseen_words.py CHECKPOINT [CHECKPOINT ...] [--split data/machine/test.jsonl]

Each sentence yields one variant per table word it contains (its first occurrence replaced);
the synonym is the table's ``i mod k``-th for the ``i``-th sentence, so every run is the same.
Every synonym is checked to be a GloVe word outside the training words of ``TRAIN``.
"""

from __future__ import annotations

import argparse
import re
from collections import defaultdict

import torch

from ltl_torchrl.data import load_commands
from ltl_torchrl.data.grammar import tokenize
from ltl_torchrl.ltl import equivalent
from ltl_torchrl.models import load_parser
from ltl_torchrl.models.glove import load_glove
from ltl_torchrl.runtime import repo_path, require_file

TRAIN = ("data/machine/train.jsonl", "data/open/train.jsonl")  # no synonym occurs in these
SYNONYMS = {  # training word -> unseen synonyms (objects: hyponyms or plurals)
    "take": ("catch", "pluck", "clutch"), "hold": ("clasp", "grip"), "possess": ("own",),
    "go": ("journey", "venture", "hike"), "house": ("dwelling", "residence", "bungalow"),
    "tree": ("maple", "birch", "elm"), "flag": ("ensign",), "apple": ("apples",),
    "pear": ("pears",), "orange": ("oranges",),
    "eventually": ("someday", "sometime", "inevitably"),
    "always": ("perpetually", "invariably", "eternally"), "forever": ("eternally", "perpetually"),
    "repeatedly": ("frequently", "habitually"), "near": ("nearby", "alongside"),
    "around": ("nearby", "about"),
}
OBJECTS = ("apple", "pear", "orange", "tree", "house", "flag")  # the rest: verbs and operators


def check_table(train_files=TRAIN) -> None:
    """Raise ``ValueError`` if a synonym is a training word or not a GloVe word."""
    seen = {w for f in train_files for c in load_commands(require_file(repo_path(f), "train"))
            for w in tokenize(c.sentence)}
    glove = load_glove().index
    for word, syns in SYNONYMS.items():
        bad = [s for s in syns if s in seen or s not in glove]
        if bad or word not in seen:
            raise ValueError(f"SYNONYMS[{word!r}]: {bad or word} seen in training or not in GloVe")


def variants(sentences: list[str]) -> list[tuple[int, str, str, str]]:
    """``(sentence index, word, synonym, new sentence)`` for each table word of each sentence."""
    out = []
    for i, s in enumerate(sentences):
        for word in dict.fromkeys(tokenize(s)):
            if word in SYNONYMS:
                syn = SYNONYMS[word][i % len(SYNONYMS[word])]
                new = re.sub(rf"\b{re.escape(word)}\b", syn, s, count=1, flags=re.IGNORECASE)
                out.append((i, word, syn, new))
    return out


def measure(parser, commands, beam: int = 10) -> dict[str, tuple[int, float, float]]:
    """``{"word -> synonym": (n, unchanged %, Exact %)}`` plus ``"all"``, ``"objects"``,
    ``"other words"`` and ``"original"`` (the unreplaced sentences' Exact)."""
    base = parser.parse([c.sentence for c in commands], width=beam)
    rows = variants([c.sentence for c in commands])
    preds = parser.parse([r[3] for r in rows], width=beam)
    groups: dict[str, list[tuple[bool, bool]]] = defaultdict(list)
    for (i, word, syn, _), p in zip(rows, preds, strict=True):
        hit = (equivalent(p, base[i]), equivalent(p, commands[i].parsed))
        groups[f"{word} -> {syn}"].append(hit)
        groups["all"].append(hit)
        groups["objects" if word in OBJECTS else "other words"].append(hit)
    gold = [(True, equivalent(p, c.parsed)) for p, c in zip(base, commands, strict=True)]
    groups["original"] = gold
    return {k: (len(v), 100 * sum(a for a, _ in v) / len(v), 100 * sum(b for _, b in v) / len(v))
            for k, v in sorted(groups.items(), key=lambda kv: ("->" in kv[0], kv[0]))}


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("checkpoints", nargs="+")
    ap.add_argument("--split", default="data/machine/test.jsonl")
    ap.add_argument("--beam", type=int, default=10)
    args = ap.parse_args()
    torch.set_num_threads(1)
    check_table()
    commands = load_commands(require_file(repo_path(args.split), "split"), require_formula=True)
    results = {path: measure(load_parser(path), commands, args.beam) for path in args.checkpoints}
    print(f"{args.split}: unchanged parse % / Exact % per replaced word (n variants)\n")
    print("| replaced | n | " + " | ".join(results) + " |")
    print("|---|---:|" + "---:|" * len(results))
    for key in next(iter(results.values())):
        n = next(iter(results.values()))[key][0]
        print(f"| {key} | {n} | " + " | ".join(
            f"{r[key][1]:.1f} / {r[key][2]:.1f}" for r in results.values()) + " |")


if __name__ == "__main__":
    main()
