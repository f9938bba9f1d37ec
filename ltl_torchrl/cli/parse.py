"""Parse commands into LTL_f and execute them (python -m ltl_torchrl.parse, or ltl-parse).

With a sentence (its words may be separate arguments): prints the best formula (simplified,
canonical infix), its pretty form, and the n-best with their log-probabilities; notes go to
stderr (unknown words: the formula is a guess; a negation the parser cannot express; input
cut at the model's max_words). With --execute, the planner then runs that formula on a map
(--map random: drawn from --seed with the formula's objects placed, such that it can be
satisfied; or a Map JSON file), prints the map, the actions and the verdict, and --gif writes
the animation (one frame a step, captioned, with a legend of the objects).

Without a sentence: JSON lines. Reads sentences from stdin, one a line, and writes one JSON
object a line, in order (one batch of 64 lines at a time):
  {"sentence": ..., "formula": the simplified best, "decoded": the best as the model decoded
   it (what evaluation scores), "nbest": [{"formula": ..., "log_prob": ...}, ...],
   "guess": bool, "negation_unsupported": bool, "unknown_words": [...] (if any),
   "note": "..." (if any)}
Stdin is read as UTF-8: bytes that are not valid UTF-8 are replaced by U+FFFD and the row's
note says so; the output is always UTF-8.

--checkpoint and --planner take a released name (supervised, iml-gen, ...: the package's
checkpoints/parser-NAME.pt, or $LTL_TORCHRL_CHECKPOINTS/) or a path. Errors (missing or wrong
checkpoint, bad option or map) print one "error:" line and exit 2.

examples:
  python -m ltl_torchrl.parse "always hold the apple and eventually go to the flag"
  python -m ltl_torchrl.parse "eventually take the apple" --execute --seed 3 --gif apple.gif
  printf 'eventually take the apple\\ngo to the tree\\n' | python -m ltl_torchrl.parse
"""

from __future__ import annotations

import argparse
import json
import sys
from collections.abc import Iterator, Sequence
from pathlib import Path
from typing import IO, TYPE_CHECKING, NoReturn

if TYPE_CHECKING:
    from ltl_torchrl.api import Parser, ParseResult

BATCH = 64  # stdin lines parsed together
INVALID_UTF8 = "the line is not valid UTF-8: its undecodable bytes were replaced by U+FFFD"


class _ArgumentParser(argparse.ArgumentParser):
    """Usage errors as one ``error:`` line (exit 2), like every other error of the command."""

    def error(self, message: str) -> NoReturn:
        self.exit(2, f"error: {message}\n")


def _arguments() -> argparse.ArgumentParser:
    prog = "ltl-parse" if sys.argv[0].endswith("ltl-parse") else "python -m ltl_torchrl.parse"
    ap = _ArgumentParser(prog=prog, description=__doc__,
                         formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("sentence", nargs="*", help="the command (none: JSON lines from stdin)")
    ap.add_argument("--checkpoint", default="supervised",
                    help="parser: a released name or a path (default: %(default)s)")
    ap.add_argument("--decode", default="beam", choices=("beam", "greedy", "mbr"))
    ap.add_argument("--beam", type=int, default=10, help="beam width, >= 1 (default: 10)")
    ap.add_argument("--execute", action="store_true",
                    help="run the planner on the formula (needs a sentence)")
    ap.add_argument("--planner", default="planner",
                    help="planner: a released name or a path (default: %(default)s)")
    ap.add_argument("--map", default="random", metavar="random|FILE",
                    help="the map: drawn at random, or a Map JSON file (default: random)")
    ap.add_argument("--seed", type=int, default=0, help="seed of the random map (default: 0)")
    ap.add_argument("--gif", metavar="PATH", help="write the execution's animation here")
    return ap


def _lines(stream: IO) -> Iterator[tuple[str, bool]]:
    """``(line, had invalid UTF-8)`` for each line of ``stream``, without its newline."""
    raw = getattr(stream, "buffer", None)
    if raw is None:  # a text stream with no bytes underneath
        for line in stream:
            yield line.rstrip("\n"), False
        return
    for line in raw:
        data = line.rstrip(b"\r\n")
        try:
            yield data.decode("utf-8"), False
        except UnicodeDecodeError:
            yield data.decode("utf-8", "replace"), True


def main(argv: Sequence[str] | None = None) -> int:
    args = _arguments().parse_args(argv)
    if args.beam < 1:
        print(f"error: --beam must be >= 1, got {args.beam}", file=sys.stderr)
        return 2
    if args.execute and not args.sentence:
        print("error: --execute needs a sentence (stdin is parsed without executing)",
              file=sys.stderr)
        return 2
    import torch  # after argparse: --help and usage errors need no torch

    from ltl_torchrl.api import Parser
    from ltl_torchrl.train.checkpoint import CheckpointError

    torch.set_num_threads(1)
    if hasattr(sys.stdout, "reconfigure"):
        sys.stdout.reconfigure(encoding="utf-8")
    try:
        parser = Parser.load(args.checkpoint, beam=args.beam, decode=args.decode)
        if not args.sentence:
            _json_lines(parser, sys.stdin)
            return 0
        sentence = " ".join(args.sentence).encode("utf-8", "surrogateescape").decode(
            "utf-8", "replace")  # undecodable argument bytes, as on stdin
        result = parser.parse(sentence)
        for note in result.notes:
            print(f"note: {note}", file=sys.stderr)
        print(result.formula)
        print(result.formula.pretty())
        print("n-best (log-probability):")
        for f, score in result.nbest:
            print(f"  {score:9.4f}  {f}")
        return _execute(result, args) if args.execute else 0
    except (CheckpointError, ValueError, KeyError, OSError, ImportError) as err:
        print(f"error: {err}", file=sys.stderr)
        return 2


def _json_lines(parser: Parser, stream: IO) -> None:
    batch: list[tuple[str, bool]] = []
    for item in _lines(stream):
        batch.append(item)
        if len(batch) == BATCH:
            _emit(parser, batch)
            batch = []
    _emit(parser, batch)


def _emit(parser: Parser, batch: list[tuple[str, bool]]) -> None:
    results = parser.parse([s for s, _ in batch]) if batch else []
    for result, (_, invalid) in zip(results, batch, strict=True):
        row = result.to_json()
        if invalid:
            row["note"] = "; ".join(filter(None, [INVALID_UTF8, row.get("note")]))
        print(json.dumps(row, ensure_ascii=False), flush=True)


def _execute(result: ParseResult, args: argparse.Namespace) -> int:
    from ltl_torchrl.api import Planner, random_map
    from ltl_torchrl.envs.maps import Map
    from ltl_torchrl.envs.render import CHARS, render_text

    planner = Planner.load(args.planner)
    if args.map == "random":
        map_, where = random_map(result.formula, seed=args.seed), f"random, seed {args.seed}"
    else:
        map_, where = Map.from_json(Path(args.map).read_text(encoding="utf-8")), args.map
    run = planner.execute(result, map_)
    legend = " ".join(f"{c}={name}" for name, c in CHARS.items())
    print(f"map ({where}; the robot v ^ < >, {legend}):")
    print(render_text(map_))
    print(f"actions: {' '.join(run.actions) or '(none)'}")
    verdict = "success" if run.success else "failure"
    print(f"{verdict}: {run.formula} {'satisfied' if run.success else 'not satisfied'} "
          f"after {run.steps} steps")
    if args.gif:
        run.save_gif(args.gif)
        print(f"wrote {args.gif} ({len(run.frames)} frames)")
    return 0
