"""Parser throughput: batched formula sampling vs one at a time, and rewards with vs without cache.

1. Decoding: ``--commands`` commands × ``--k`` (128) samples each, ε = 0.15, one batched
   ``Parser.sample`` call, against a reference that decodes one formula per call (batch 1) —
   the same model and budget; rates are formulas per second, ratio printed.
2. Rewards: the sampled formulas go through ``FormulaRewards`` with a ``PlannerScorer``
   (acceptance short-circuit, then the planner's likelihood of the k demos) twice: with the
   cache (the second pass is all hits) and with ``cache=False``; rates are (command, formula)
   rewards per second.
3. Scoring: the sampled formulas' ``log p(z | x)`` by ``Parser.score`` (length-sorted chunks,
   each cut after its longest formula and sentence: what ``weak.rerank`` ranks its pools with)
   against ``formula_log_prob`` over the same formulas in insertion order, chunks of 4096;
   rates are formulas per second, ratio printed, values checked equal.

Uses the parser checkpoint and planner checkpoint when given/present (else fresh models, which
accept few formulas: the planner is then called rarely), and ``data/machine/train.jsonl``.

    OMP_NUM_THREADS=1 .venv/bin/python benchmarks/bench_parser.py [--parser P] [--planner P]
"""

from __future__ import annotations

import argparse
import time
from pathlib import Path

import torch

from ltl_torchrl.data import load_commands
from ltl_torchrl.envs.parse_env import FormulaRewards
from ltl_torchrl.models import (
    CompositionalPlanner,
    Parser,
    ParserConfig,
    PlannerScorer,
    WordVocab,
    load_parser,
    load_planner,
)

ROOT = Path(__file__).resolve().parents[1]


def timed(fn):
    start = time.perf_counter()
    out = fn()
    return out, time.perf_counter() - start


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--data", default=str(ROOT / "data/machine/train.jsonl"))
    ap.add_argument("--parser", default=str(ROOT / "checkpoints/parser-supervised.pt"))
    ap.add_argument("--planner", default=str(ROOT / "checkpoints/planner.pt"))
    ap.add_argument("--commands", type=int, default=16)
    ap.add_argument("--k", type=int, default=128)
    ap.add_argument("--reference", type=int, default=128, help="formulas decoded one by one")
    ap.add_argument("--max-len", type=int, default=20)
    args = ap.parse_args()
    torch.set_num_threads(1)
    torch.manual_seed(0)
    commands = load_commands(args.data)[: args.commands]
    if Path(args.parser).is_file():
        parser, which = load_parser(args.parser), args.parser
    else:
        parser = Parser(WordVocab.build(c.sentence for c in commands), ParserConfig(glove=False))
        which = "fresh parser"
    parser.eval()
    planner = load_planner(args.planner) if Path(args.planner).is_file() else CompositionalPlanner()
    pwhich = args.planner if Path(args.planner).is_file() else "fresh planner"
    sentences = [c.sentence for c in commands]
    g = torch.Generator().manual_seed(0)

    with torch.no_grad():
        enc = parser.encode(*parser.tokenize(sentences))
        parser.sample(enc, 2, args.max_len, 0.15, g)  # warm-up
        dec, t_batch = timed(lambda: parser.sample(enc, args.k, args.max_len, 0.15, g))
        one = [parser.encode(*parser.tokenize([s])) for s in sentences]

        def reference():
            for i in range(args.reference):
                parser.sample(one[i % len(one)], 1, args.max_len, 0.15, g)

        _, t_ref = timed(reference)
    n_batch = dec.tokens.shape[0]
    r_batch, r_ref = n_batch / t_batch, args.reference / t_ref
    print(f"parser: {which}; planner: {pwhich}; {len(commands)} commands, budget {args.max_len}")
    print(f"decode  batched {len(commands)}x{args.k}: {r_batch:9.0f} formulas/s "
          f"({n_batch} in {t_batch:.2f} s)")
    print(f"decode  one at a time:      {r_ref:9.0f} formulas/s "
          f"({args.reference} in {t_ref:.2f} s)   ratio {r_batch / r_ref:.1f}x")

    with torch.no_grad():
        rows = torch.arange(len(commands)).repeat_interleave(args.k)
        fast, t_fast = timed(lambda: parser.score(enc, rows, dec.tokens))
        slow, t_slow = timed(lambda: torch.cat([
            parser.formula_log_prob(enc.index(rows[i: i + 4096]), dec.tokens[i: i + 4096])
            for i in range(0, n_batch, 4096)]))
    assert torch.allclose(fast, slow, atol=1e-3)
    print(f"score   sorted, trimmed chunks: {n_batch / t_fast:9.0f} formulas/s ({t_fast:.2f} s)")
    print(f"score   full-width chunks:      {n_batch / t_slow:9.0f} formulas/s ({t_slow:.2f} s)"
          f"   ratio {t_slow / t_fast:.1f}x")

    formulas = [parser.formulas.decode(row) for row in dec.tokens.tolist()]
    cmd_ids = [i // args.k for i in range(n_batch)]
    traces = [[d.trace for d in c.demos] for c in commands]
    scorer = PlannerScorer(planner, [c.demos for c in commands])
    cached = FormulaRewards(traces, scorer)
    r1, t1 = timed(lambda: cached(cmd_ids, formulas))
    r2, t2 = timed(lambda: cached(cmd_ids, formulas))
    uncached = FormulaRewards(traces, scorer, cache=False)
    r3, t3 = timed(lambda: uncached(cmd_ids, formulas))
    assert torch.allclose(r1, r2) and torch.allclose(r1, r3, atol=1e-5)
    distinct = len(set(zip(cmd_ids, formulas, strict=True)))
    accepted = sum(cached.accepted(c, f) for c, f in set(zip(cmd_ids, formulas, strict=True)))
    print(f"rewards {n_batch} pairs ({distinct} distinct, {accepted} accepted -> "
          f"{cached.scored} sent to the planner in {cached.scorer_calls} call)")
    print(f"rewards with cache, first pass:  {n_batch / t1:9.0f} /s ({t1:.2f} s)")
    print(f"rewards with cache, second pass: {n_batch / t2:9.0f} /s ({t2:.3f} s)")
    print(f"rewards without cache:           {n_batch / t3:9.0f} /s ({t3:.2f} s)   "
          f"cached 2nd pass {t3 / t2:.0f}x faster")


if __name__ == "__main__":
    main()
