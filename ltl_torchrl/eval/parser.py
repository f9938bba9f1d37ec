"""Score parsers and baselines on a split: ``python -m ltl_torchrl.eval parser ...``.

    python -m ltl_torchrl.eval parser --checkpoint checkpoints/parser-supervised.pt \\
        --split data/machine/test.jsonl [--planner checkpoints/planner.pt] [--json]
    python -m ltl_torchrl.eval parser --random --split data/machine/test.jsonl [--planner P]
    python -m ltl_torchrl.eval parser --truth --split data/machine/test.jsonl --planner P
    python -m ltl_torchrl.eval parser --objects --split data/machine/test.jsonl [--planner P]
    python -m ltl_torchrl.eval parser --checkpoint checkpoints/parser-seq2seq.pt --split ...
    python -m ltl_torchrl.eval parser --checkpoint runs/a.pt runs/b.pt ... --split ... [--planner P]
    python -m ltl_torchrl.eval parser --checkpoint P --split data/everyday/test.jsonl \\
        --by construction --by novelty [--train data/open/train.jsonl]

A parser checkpoint is decoded with masked beam search (``--decode``, ``--beam``; the beam
rescored with ``--length-penalty`` / ``--coverage``, GNMT's penalties, off by default; ``--decode
mbr`` reranks it by execution with weights ``--mbr-cover`` λ, ``--mbr-covered`` μ) and scored
by Exec / Seq / Exact (+ Plan with ``--planner``); ``--random`` scores uniformly drawn valid
formulas (the Random baseline), ``--truth`` the true formulas (Plan's ceiling for a planner),
``--objects`` the disjunction of the true formula's atoms ("reach one of the named objects":
what Exec alone rewards, with no temporal meaning);
a seq2seq checkpoint (the end-to-end baseline) is run greedily on every demo map and scored by
Plan. ``--by`` adds rows per construction (sequencing, until, avoidance, else the class) or per
novelty against the parser's training split (``--train``): an unseen construction, else an
unseen word, else seen words. Several checkpoints (seeds of one recipe) are scored one by one,
and a last row gives the mean ± sd of each metric over them (``--json``: ``{"runs": [...],
"spread": {...}}``). Errors print one line and exit 2.
"""

from __future__ import annotations

import argparse
import json
import sys
import time
from collections.abc import Sequence
from pathlib import Path

import torch

from ltl_torchrl.data import DatasetError, load_commands
from ltl_torchrl.envs.formula_mask import FormulaMask, random_formulas
from ltl_torchrl.eval.metrics import (
    construction_label,
    format_table,
    novelty_labels,
    plan_only,
    score_predictions,
    spread,
)
from ltl_torchrl.ltl import Atom, Formula, Vocabulary, disj
from ltl_torchrl.models import Parser, load_planner
from ltl_torchrl.models.glove import GloveMissing
from ltl_torchrl.models.mbr import MBR
from ltl_torchrl.models.minilm import MiniLMMissing
from ltl_torchrl.models.seq2seq import Seq2SeqAgent
from ltl_torchrl.runtime import CheckpointError, load_checkpoint


def random_predictions(n: int, max_len: int = 20, seed: int = 0,
                       vocab: Vocabulary | None = None) -> list[Formula]:
    """``n`` formulas drawn with a valid token uniformly at every step (Random baseline)."""
    vocab = vocab or Vocabulary()
    ids = random_formulas(FormulaMask(vocab, max_len), n, torch.Generator().manual_seed(seed))
    return [vocab.decode(row) for row in ids.tolist()]


def named_objects(formula: Formula) -> Formula:
    """``a | b | ...`` over the atoms of ``formula`` (sorted): grounded, "walk towards one of
    them until you reach it", which accepts any demonstration that goes straight to one."""
    return disj(*(Atom(a) for a in sorted(formula.atoms())))


#: Predictions made from each command's true formula (``evaluate(gold=...)``): row name, maker.
GOLD = {"truth": ("true formulas", lambda f: f), "objects": ("named objects", named_objects)}


def evaluate(commands: Sequence, *, parser: Parser | None = None,
             agent: Seq2SeqAgent | None = None, planner=None, decode: str = "beam",
             beam: int = 10, max_len: int | None = None, seed: int = 0,
             gold: str | None = None, length_penalty: float = 0.0, coverage: float = 0.0,
             groups: dict[str, list[str]] | None = None, mbr: MBR | None = None) -> dict:
    """The report of one model (``parser``), the seq2seq ``agent``, formulas made from the gold
    ones (``gold="truth"``: the true formulas, the planner's ceiling for Plan; ``"objects"``:
    their :func:`named_objects`), or Random (none of these). ``length_penalty`` and
    ``coverage`` rescore the parser's beam (``AttnDecoder.beam_search``); ``mbr`` are the
    settings of ``decode="mbr"`` (default :class:`~ltl_torchrl.models.mbr.MBR`); ``groups`` are
    :func:`score_predictions`'s.

    Raises ``ValueError`` for a beam or a length budget below 1 (``max_len=None``: the
    model's own)."""
    if beam < 1:
        raise ValueError(f"the beam width must be at least 1, got {beam}")
    if max_len is not None and max_len < 1:
        raise ValueError(f"the formula length budget (max_len) must be at least 1, got {max_len}")
    start = time.perf_counter()
    if agent is not None:
        rows = [(c, d) for c in commands for d in c.demos]
        out = agent.rollout([c.sentence for c, _ in rows], [d.map for _, d in rows])
        traces, k = [], 0
        for c in commands:
            traces.append(out["traces"][k: k + len(c.demos)])
            k += len(c.demos)
        report = plan_only(commands, traces)
        report["model"] = "seq2seq"
    else:
        if gold is not None:
            name, make = GOLD[gold]
            preds = [make(c.parsed) for c in commands]
        elif parser is not None:
            preds = parser.parse([c.sentence for c in commands], mode=decode, width=beam,
                                 max_len=max_len, length_penalty=length_penalty,
                                 coverage=coverage, mbr=mbr)
            name = f"parser ({decode}{f' {beam}' if decode != 'greedy' else ''})"
        else:
            preds = random_predictions(len(commands), max_len or 20, seed)
            name = "random"
        report = score_predictions(commands, preds, planner=planner, groups=groups)
        report["model"] = name
        report["predictions"] = [str(p) for p in preds]
    report["seconds"] = time.perf_counter() - start
    return report


def load_model(path: str | None):
    """``(parser, None)``, ``(None, seq2seq agent)``, or ``(None, None)`` for no path."""
    if path is None:
        return None, None
    payload = load_checkpoint(path)
    kind = payload.get("kind")
    if kind == "parser":
        return Parser.from_payload(payload).eval(), None
    if kind == "seq2seq":
        return None, Seq2SeqAgent.from_payload(payload)
    raise CheckpointError(f"{path} is a {kind!r} checkpoint; expected a parser or seq2seq one")


GROUPINGS = ("construction", "novelty")


def groupings(commands: Sequence, split: str, names: Sequence[str],
              train: str | None = None) -> dict[str, list[str]]:
    """A label per command for each grouping of ``--by`` (novelty against the ``train``
    split, default ``train.jsonl`` beside ``split``)."""
    out = {}
    for name in dict.fromkeys(names):
        if name == "construction":
            out[name] = [construction_label(c.parsed, c.cls) for c in commands]
        else:
            path = Path(train) if train else Path(split).with_name("train.jsonl")
            if not path.is_file():
                where = "--train" if train else f"the training split beside {split}"
                raise ValueError(f"--by novelty: {path} ({where}) does not exist")
            out[name] = novelty_labels(commands, load_commands(path, require_formula=True))
    return out


def add_arguments(p: argparse.ArgumentParser) -> argparse.ArgumentParser:
    p.add_argument("--checkpoint", nargs="+", metavar="PATH",
                   help="parser or seq2seq checkpoint(s); several: each, then mean ± sd")
    p.add_argument("--random", action="store_true", help="score the Random baseline")
    p.add_argument("--truth", action="store_true",
                   help="score the true formulas (Plan: the planner's ceiling)")
    p.add_argument("--objects", action="store_true",
                   help="score the disjunction of each true formula's atoms")
    p.add_argument("--split", required=True, help="a JSON Lines split with formulas")
    p.add_argument("--planner", help="planner checkpoint, for Plan (parser and Random)")
    p.add_argument("--decode", default="beam", choices=("beam", "greedy", "mbr"),
                   help="beam search, greedy, or the beam reranked by execution (mbr, "
                        "docs/spec.md §5.11)")
    p.add_argument("--mbr-cover", type=float, default=MBR.cover, metavar="LAMBDA",
                   help="mbr: weight of how likely the other readings' demonstrations are "
                        "accepted (Exec's question)")
    p.add_argument("--mbr-covered", type=float, default=MBR.covered, metavar="MU",
                   help="mbr: weight of how likely the reading's own demonstrations satisfy "
                        "the others (Plan's question)")
    p.add_argument("--mbr-maps", type=int, default=MBR.maps, metavar="N",
                   help="mbr: worlds sampled per command")
    p.add_argument("--beam", type=int, default=10)
    p.add_argument("--length-penalty", type=float, default=0.0, metavar="ALPHA",
                   help="rescore the beam by GNMT's length penalty (0: off)")
    p.add_argument("--coverage", type=float, default=0.0, metavar="BETA",
                   help="rescore the beam by GNMT's attention coverage penalty (0: off)")
    p.add_argument("--max-len", type=int, default=None, help="formula length budget")
    p.add_argument("--seed", type=int, default=0)
    p.add_argument("--classes", action="store_true", help="table rows per class too")
    p.add_argument("--by", action="append", default=[], choices=GROUPINGS,
                   help="rows per construction (sequence, until, avoid, else the class) or per "
                        "novelty (a construction or a word the training split never has); "
                        "repeatable")
    p.add_argument("--train", metavar="FILE",
                   help="--by novelty: the parser's training split (default: train.jsonl "
                        "beside --split)")
    p.add_argument("--json", action="store_true", help="print the report as JSON")
    return p


def run(args: argparse.Namespace) -> dict:
    torch.set_num_threads(1)
    gold = [g for g in GOLD if getattr(args, g)]  # the --truth / --objects flags
    if bool(args.checkpoint) + bool(args.random) + len(gold) != 1:
        raise ValueError("give one of --checkpoint PATH, --random, --truth, --objects")
    mbr = MBR(maps=args.mbr_maps, cover=args.mbr_cover, covered=args.mbr_covered)
    commands = load_commands(args.split, require_formula=True)
    groups = groupings(commands, args.split, args.by, args.train)
    paths = args.checkpoint or [None]
    models = [load_model(path) for path in paths]  # a bad path fails before any scoring
    planner = (load_planner(args.planner)
               if args.planner and any(agent is None for _, agent in models) else None)
    reports = []
    for path, (parser, agent) in zip(paths, models, strict=True):
        report = evaluate(commands, parser=parser, agent=agent,
                          planner=planner if agent is None else None, decode=args.decode,
                          beam=args.beam, max_len=args.max_len, seed=args.seed,
                          gold=gold[0] if gold else None,
                          length_penalty=args.length_penalty, coverage=args.coverage,
                          groups=groups, mbr=mbr)
        report.update(split=args.split, checkpoint=path, planner=args.planner)
        reports.append(report)
    several = len(reports) > 1
    runs = spread([r["overall"] for r in reports]) if several else None
    out = {"runs": reports, "spread": runs} if several else report
    if args.json:
        print(json.dumps(out, indent=2, sort_keys=True))
    else:
        names = {(f"{i}. {r['checkpoint']}" if several else r["model"]): r
                 for i, r in enumerate(reports, 1)}
        print(format_table(names, classes=args.classes, runs=runs, by=list(groups)))
        seconds = sum(r["seconds"] for r in reports)
        print(f"{len(commands)} commands from {args.split} in {seconds:.1f} s"
              + (f"; Plan with {args.planner}" if planner is not None else ""))
    return out


def main(args: argparse.Namespace | Sequence[str] | None = None) -> int:
    """The ``parser`` subcommand of ``python -m ltl_torchrl.eval`` (:mod:`ltl_torchrl.cli.eval`:
    parsed ``args``) or a test's argv; input errors are one ``error:`` line and return 2."""
    if not isinstance(args, argparse.Namespace):
        ap = argparse.ArgumentParser(prog="python -m ltl_torchrl.eval parser",
                                     description=__doc__.splitlines()[0])
        args = add_arguments(ap).parse_args(args)
    try:
        run(args)
    except (DatasetError, CheckpointError, GloveMissing, MiniLMMissing, ValueError,
            OSError) as err:
        print(f"error: {err}", file=sys.stderr)
        return 2
    return 0
