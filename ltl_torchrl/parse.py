"""Parse commands into LTL_f: ``python -m ltl_torchrl.parse --checkpoint PATH ["sentence"]``.

With a sentence: prints the formula (canonical infix) and its pretty form. Without one: reads
sentences from stdin, one a line, and writes one JSON object a line,
``{"sentence": ..., "formula": ...}`` (plus ``"unknown_words"`` when some were not in the
training vocabulary). Inputs with no usable word (empty, punctuation only, only unknown words)
still get a formula, with a note on stderr (or ``"note"`` in the JSON); sentences longer than
the model's ``max_words`` are cut. Errors (missing or wrong checkpoint) print one line, exit 2.

    $ python -m ltl_torchrl.parse --checkpoint checkpoints/parser-supervised.pt \\
          "always hold the apple and eventually go to the flag"
"""

from __future__ import annotations

import argparse
import json
import sys
from collections.abc import Sequence

import torch

from ltl_torchrl.data.grammar import tokenize
from ltl_torchrl.ltl import parse
from ltl_torchrl.models.parser import Parser
from ltl_torchrl.trainer.checkpoint import CheckpointError, load_checkpoint


def _note(parser: Parser, sentence: str) -> str | None:
    words = tokenize(sentence)
    if not words:
        return "no words in the input; the formula is the model's guess for an empty command"
    if all(w not in parser.words.index for w in words):
        return "none of the words is known to the model; the formula is a guess"
    if len(words) > parser.config.max_words:
        return f"only the first {parser.config.max_words} of {len(words)} words were read"
    return None


def parse_lines(parser: Parser, sentences: Sequence[str], decode: str = "beam", beam: int = 10
                ) -> list[dict]:
    """``{"sentence", "formula"[, "unknown_words", "note"]}`` per sentence (one batch)."""
    formulas = parser.parse(list(sentences), mode=decode, width=beam) if sentences else []
    out = []
    for s, f in zip(sentences, formulas, strict=True):
        row = {"sentence": s, "formula": str(f)}
        unknown = parser.words.unknown(s)
        if unknown:
            row["unknown_words"] = unknown
        note = _note(parser, s)
        if note:
            row["note"] = note
        out.append(row)
    return out


def main(argv: Sequence[str] | None = None) -> int:
    ap = argparse.ArgumentParser(prog="python -m ltl_torchrl.parse",
                                 description=__doc__.splitlines()[0])
    ap.add_argument("--checkpoint", default="checkpoints/parser-supervised.pt")
    ap.add_argument("--decode", default="beam", choices=("beam", "greedy"))
    ap.add_argument("--beam", type=int, default=10)
    ap.add_argument("sentence", nargs="*", help="the command (words may be separate args)")
    args = ap.parse_args(argv)
    torch.set_num_threads(1)
    try:
        parser = Parser.from_payload(load_checkpoint(args.checkpoint, kind="parser")).eval()
    except (CheckpointError, ValueError, KeyError) as err:
        print(f"error: {err}", file=sys.stderr)
        return 2
    if args.sentence:
        [row] = parse_lines(parser, [" ".join(args.sentence)], args.decode, args.beam)
        if "note" in row:
            print(f"note: {row['note']}", file=sys.stderr)
        print(row["formula"])
        print(parse(row["formula"]).pretty())
        return 0
    batch: list[str] = []
    for line in sys.stdin:
        batch.append(line.rstrip("\n"))
        if len(batch) == 64:
            _emit(parser, batch, args)
            batch = []
    _emit(parser, batch, args)
    return 0


def _emit(parser: Parser, batch: list[str], args) -> None:
    for row in parse_lines(parser, batch, args.decode, args.beam):
        print(json.dumps(row, ensure_ascii=False), flush=True)


if __name__ == "__main__":
    sys.exit(main())
