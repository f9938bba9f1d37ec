"""Decoding by execution (``--decode mbr``) against the beam it reranks, in one run.

The same ``--commands`` commands are parsed by the weak parser's beam of width 10 and by MBR
over that beam (``models.mbr``: 32 sampled worlds a command, the oracle demonstrating every
candidate); rates are commands per second, ratio printed. MBR's cost is the oracle's searches.

    OMP_NUM_THREADS=1 .venv/bin/python benchmarks/bench_mbr.py [--parser P] [--commands N]
"""

from __future__ import annotations

import argparse
import time
from pathlib import Path

import torch

from ltl_torchrl.data import load_commands
from ltl_torchrl.models import load_parser

ROOT = Path(__file__).resolve().parents[1]


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--data", default=str(ROOT / "data/machine/test.jsonl"))
    ap.add_argument("--parser", default=str(ROOT / "checkpoints/parser-weak.pt"))
    ap.add_argument("--commands", type=int, default=60)
    args = ap.parse_args()
    torch.set_num_threads(1)
    sentences = [c.sentence for c in load_commands(args.data)][: args.commands]
    parser = load_parser(args.parser)
    rates = {}
    for mode in ("beam", "mbr"):
        start = time.perf_counter()
        parser.parse(sentences, mode=mode)
        rates[mode] = len(sentences) / (time.perf_counter() - start)
        print(f"{mode:5s} {rates[mode]:8.1f} commands/s", flush=True)
    print(f"mbr / beam: {rates['mbr'] / rates['beam']:.3f}x ({len(sentences)} commands)")


if __name__ == "__main__":
    main()
