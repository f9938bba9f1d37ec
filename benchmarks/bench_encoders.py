"""The cost of reading words: frozen GloVe rows against frozen MiniLM vectors, in one run.

Three costs per ``model.embeddings`` (``frozen``, the reference, and ``minilm``), each for
``--sentences`` everyday test sentences on one thread:

1. *first read*: ``Parser.tokenize`` of sentences the parser has never seen (GloVe: row
   lookups; MiniLM: one forward pass of the 6-layer encoder per 64 sentences);
2. *again*: the same sentences once more (cached: both are id lookups);
3. *parse*: ``Parser.parse`` with beam 10 of new sentences, encoder and decoder included.

Rates are sentences per second; the ratio is MiniLM's against GloVe's.

    OMP_NUM_THREADS=1 .venv/bin/python benchmarks/bench_encoders.py [--sentences 150]
"""

from __future__ import annotations

import argparse
import time
from pathlib import Path

import torch

from ltl_torchrl.data import load_commands
from ltl_torchrl.models import Parser, ParserConfig, WordVocab
from ltl_torchrl.models.minilm import DIM

ROOT = Path(__file__).resolve().parents[1]
CONFIGS = {"frozen": ParserConfig(), "minilm": ParserConfig(embeddings="minilm", emb_dim=DIM)}


def rates(config: ParserConfig, train: list[str], test: list[str]) -> dict[str, float]:
    """Sentences per second of the three costs (module doc) for a fresh parser."""
    torch.manual_seed(0)
    p = Parser(WordVocab.build(train), config).eval()
    half = len(test) // 2
    out = {}
    start = time.perf_counter()
    p.tokenize(test[:half])
    out["first read"] = half / (time.perf_counter() - start)
    start = time.perf_counter()
    p.tokenize(test[:half])
    out["again"] = half / (time.perf_counter() - start)
    start = time.perf_counter()
    p.parse(test[half:], width=10)
    out["parse (beam 10)"] = (len(test) - half) / (time.perf_counter() - start)
    return out


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--sentences", type=int, default=150)
    args = ap.parse_args()
    torch.set_num_threads(1)
    data = ROOT / "data" / "everyday"
    train = [c.sentence for c in load_commands(data / "train.jsonl")]
    test = [c.sentence for c in load_commands(data / "test.jsonl")][: args.sentences]
    Parser(WordVocab.build(train[:1]), CONFIGS["minilm"])  # load MiniLM outside the timings
    result = {name: rates(cfg, train, test) for name, cfg in CONFIGS.items()}
    print(f"{len(test)} sentences of data/everyday/test.jsonl, one thread (sentences/s)")
    print(f"{'':18}{'frozen GloVe':>14}{'MiniLM':>10}{'ratio':>8}")
    for key in result["frozen"]:
        g, m = result["frozen"][key], result["minilm"][key]
        print(f"{key:18}{g:14.1f}{m:10.1f}{m / g:8.3g}x")


if __name__ == "__main__":
    main()
