"""Acceptance checks per second: cached DFA vs direct evaluation, on random grounded formulas.

    python benchmarks/bench_ltl.py [--formulas 200] [--traces 50] [--steps 20] [--seed 0]

Formulas: the six Manna–Pnueli classes (paper shapes, size <= 20 before grounding) and general
formulas over every operator, all grounded (so up to 12 propositions).  Traces: random letters
over each formula's propositions.  Both paths check the same (formula, trace) pairs and must
agree; the ratio is measured in the same run (best of ``--repeats`` timings each).
"""

from __future__ import annotations

import argparse
import random
import time

from ltl_torchrl.ltl import (
    CLASSES,
    accepts,
    dfa_for,
    equivalent,
    ground,
    sample_formula,
    sample_general,
)


def make_formulas(rng: random.Random, n: int) -> list:
    out = []
    for i in range(n):
        if i % 4 == 3:
            f = sample_general(rng, 12, min_size=3)
        else:
            f = sample_formula(CLASSES[i % len(CLASSES)], rng, max_size=20, max_atoms=3)
        out.append(ground(f))
    return out


def make_traces(rng: random.Random, f, n: int, steps: int) -> list[list[frozenset[str]]]:
    props = sorted(f.atoms())
    return [
        [frozenset(p for p in props if rng.random() < 0.5) for _ in range(steps)]
        for _ in range(n)
    ]


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--formulas", type=int, default=200)
    ap.add_argument("--traces", type=int, default=50)
    ap.add_argument("--steps", type=int, default=20)
    ap.add_argument("--seed", type=int, default=0)
    ap.add_argument("--repeats", type=int, default=3)
    args = ap.parse_args()
    rng = random.Random(args.seed)
    formulas = make_formulas(rng, args.formulas)
    traces = [make_traces(rng, f, args.traces, args.steps) for f in formulas]
    checks = args.formulas * args.traces

    def check_all(check):
        return [[check(f, tr) for tr in trs] for f, trs in zip(formulas, traces, strict=True)]

    def timed(fn, repeats):
        """Best wall time of ``repeats`` runs (the machine is shared), and the last result."""
        best = float("inf")
        for _ in range(repeats):
            t0 = time.perf_counter()
            out = fn()
            best = min(best, time.perf_counter() - t0)
        return best, out

    def cold():
        dfa_for.cache_clear()
        return check_all(lambda f, tr: dfa_for(f).accepts(tr))

    t_direct, direct = timed(lambda: check_all(accepts), args.repeats)
    t_cold, cold_out = timed(cold, args.repeats)
    t_warm, warm = timed(lambda: check_all(lambda f, tr: dfa_for(f).accepts(tr)), args.repeats)
    if not direct == cold_out == warm:
        raise SystemExit("MISMATCH between direct evaluation and the DFA")

    def build():
        dfa_for.cache_clear()
        return [dfa_for(f).explore().num_states for f in formulas]

    t_build, sizes = timed(build, 1)
    sizes.sort()

    pairs = list(zip(formulas[::2], formulas[1::2], strict=False))
    dfa_for.cache_clear()
    t_equiv, _ = timed(lambda: [equivalent(f, g) for f, g in pairs], 1)

    rate = checks / t_direct
    print(f"{args.formulas} grounded formulas x {args.traces} traces x {args.steps} steps "
          f"({sum(map(sum, direct))} accepted of {checks})\n")
    print("| path | checks/s | time (s) | speed-up vs direct |")
    print("|---|---:|---:|---:|")
    print(f"| direct evaluation (`accepts`) | {rate:,.0f} | {t_direct:.3f} | 1.0x |")
    for name, t in (("DFA, cold (lazy build included)", t_cold), ("DFA, warm (cached)", t_warm)):
        print(f"| {name} | {checks / t:,.0f} | {t:.3f} | {t_direct / t:.1f}x |")
    per_formula = 1e3 * t_build / len(formulas)
    print(f"\nfull DFA construction (`explore`): {t_build:.2f} s total, {per_formula:.1f} "
          f"ms/formula; states median {sizes[len(sizes) // 2]}, max {sizes[-1]}")
    print(f"equivalence of grounded formula pairs (product BFS, DFA construction included): "
          f"{1e3 * t_equiv / len(pairs):.1f} ms/pair over {len(pairs)} pairs")


if __name__ == "__main__":
    main()
