"""The beam, rerank and compose rounds of the IML memory: a parser's beam over the training
commands, its pick among each command's mined formulas and the joins of its readings of the
clauses, rewarded, join the memory — accepted formulas
only, the truth among them when the parser reads it."""

import torch

from ltl_torchrl.data import generate
from ltl_torchrl.data.demonstrators import RationalScorer
from ltl_torchrl.envs.parse_env import FormulaRewards, accepts_all
from ltl_torchrl.losses.iml import PseudoGold
from ltl_torchrl.ltl import equivalent, parse
from ltl_torchrl.models import load_parser
from ltl_torchrl.train.common import REPO_ROOT
from ltl_torchrl.train.parser.config import Config
from ltl_torchrl.train.parser.memory import (
    beam_round,
    compose_round,
    composed_commands,
    fit_lexicon,
    named_pools,
    recombined,
    rerank_round,
)


def test_beam_round_offers_the_parsers_accepted_beam_to_the_memory():
    torch.manual_seed(0)
    commands = generate(num_commands=30, demos=2, seed=3).splits["train"][:12]
    parser = load_parser(REPO_ROOT / "checkpoints" / "parser-supervised.pt")
    demos = [c.demos for c in commands]
    traces = [[d.trace for d in c.demos] for c in commands]
    rewards = FormulaRewards(traces, RationalScorer(demos))
    memory = PseudoGold(size=4, keep=16)
    parser.train()
    counts = beam_round(memory, rewards, parser, [c.sentence for c in commands], width=5)
    assert counts["beamed"] == 5 * len(commands)
    assert 0 < counts["beam_added"] <= counts["beamed"]
    for c, slot in memory.memory.items():  # only formulas that accept every demonstration
        assert all(accepts_all(f, traces[c]) for f in slot)
    found = sum(any(equivalent(f, commands[c].parsed) for f in memory.memory.get(c, {}))
                for c in range(len(commands)))
    assert found >= 0.8 * len(commands)  # the supervised parser's beam holds the truth
    assert parser.training  # the beam ran in eval mode and gave the mode back


def test_rerank_round_lets_the_parser_pick_the_truth_among_the_mined_pool():
    """The supervised parser ranks each command's pool of mined formulas: its top picks hold
    the truth wherever the pool does, and the round skips what the memory already holds."""
    commands = generate(num_commands=30, demos=2, seed=3).splits["train"][:12]
    parser = load_parser(REPO_ROOT / "checkpoints" / "parser-supervised.pt")
    traces = [[d.trace for d in c.demos] for c in commands]
    rewards = FormulaRewards(traces, RationalScorer([c.demos for c in commands]))
    cfg = Config(method="iml")
    cfg.weak.mine, cfg.weak.rerank, cfg.weak.rerank_pool = 4, 2, 64
    pools = named_pools(rewards, cfg, [sorted(c.parsed.atoms()) for c in commands])
    assert all(len(p) <= 64 for p in pools) and max(len(p) for p in pools) > 4
    tokens, lengths = parser.tokenize([c.sentence for c in commands])
    memory = PseudoGold(size=4, keep=8)
    counts = rerank_round(memory, rewards, parser, tokens, lengths, pools, k=2)
    assert counts["reranked"] <= 2 * len(commands) and counts["rerank_added"] > 0
    in_pool = [c for c in range(len(commands))
               if any(equivalent(f, commands[c].parsed) for f in pools[c])]
    found = [c for c in in_pool
             if any(equivalent(f, commands[c].parsed) for f in memory.memory.get(c, {}))]
    assert len(in_pool) >= 8 and len(found) >= 0.8 * len(in_pool)
    for c, slot in memory.memory.items():  # only formulas that accept every demonstration
        assert all(accepts_all(f, traces[c]) for f in slot)


def test_compose_round_offers_the_accepted_joins_of_the_clauses_readings():
    commands = generate(num_commands=80, demos=2, seed=4).splits["train"][:40]
    parser = load_parser(REPO_ROOT / "checkpoints" / "parser-supervised.pt")
    traces = [[d.trace for d in c.demos] for c in commands]
    rewards = FormulaRewards(traces, RationalScorer([c.demos for c in commands]))
    cfg = Config(method="iml")
    cfg.weak.compose, cfg.weak.compose_from = 1, 1
    memory = PseudoGold(size=4, keep=8)
    sentences = [c.sentence for c in commands]
    joined = set()
    counts = compose_round(memory, rewards, parser, sentences, cfg, joined=joined)
    assert counts["composed"] > len(commands) and counts["compose_added"] > 0
    assert len(joined) == counts["composed"]  # the offered pairs, for the lexicon to skip
    for c, slot in memory.memory.items():  # only formulas that accept every demonstration
        assert all(accepts_all(f, traces[c]) for f in slot)
    multi = [c for c in range(len(commands)) if commands[c].parsed.op in ("&", "|")]
    found = [c for c in multi
             if any(equivalent(f, commands[c].parsed) for f in memory.memory.get(c, {}))]
    assert len(multi) >= 8 and len(found) >= 0.8 * len(multi)  # clauses joined at the root
    again = compose_round(memory, rewards, parser, sentences, cfg)
    assert again["composed"] < counts["composed"]  # what the memory holds is not offered again
    cfg.weak.compose_from = 3  # only the commands with three connectives or more
    few = [c for c, s in enumerate(sentences) if s.split().count("and")
           + s.split().count("or") < 3]
    fresh = PseudoGold(size=4, keep=8)
    compose_round(fresh, rewards, parser, sentences, cfg)
    assert few and fresh.memory and not set(fresh.memory) & set(few)


def test_the_lexicon_learns_from_the_memory_but_the_joins_composition_offered():
    sentences = ["go to the tree", "hold the apple and go to the tree or take the pear and go "
                 "to the house", "take the pear or hold the apple"]
    cfg = Config(method="iml")
    cfg.weak.compose, cfg.weak.compose_from = 1, 3
    assert composed_commands(sentences, cfg) == [1]
    memory = PseudoGold(size=2, keep=2)
    memory.update([0, 1, 1, 2], [parse(f) for f in ("F tree", "F apple", "F pear", "F pear")],
                  [1.0] * 4)
    fitted = []

    class Recorder:
        def fit(self, ws, formulas):
            fitted.append((ws, formulas))

    words = [[3, 4], [5, 6], [7, 8]]
    fit_lexicon(Recorder(), memory, words, {(1, parse("F apple")), (2, parse("F pear"))})
    assert fitted[0] == ([[3, 4], [5, 6]], [[parse("F tree")], [parse("F pear")]])
    fit_lexicon(Recorder(), memory, words)  # nothing skipped
    assert fitted[1][0] == words and len(fitted[1][1][1]) == 2


def test_recombined_joins_the_short_commands_best_formulas_only():
    sentences = ["eventually go to the tree", "always hold the pear",
                 "at some point take the apple",
                 "go to the flag and hold the pear and take the apple or go to the house"]
    memory = PseudoGold(size=1, keep=4)
    memory.update([0, 0, 1, 2, 3], [parse("F tree"), parse("G tree"), parse("G pear"),
                                    parse("F apple"), parse("F flag")], [0.9, 0.1, 1, 1, 1])
    cfg = Config(method="iml")
    cfg.weak.recombine, cfg.weak.compose_from = 40, 3
    long = set(composed_commands(sentences, cfg))
    assert long == {3}
    pairs = recombined(memory, sentences, cfg, torch.Generator().manual_seed(0), long)
    assert pairs and len(pairs) <= 40
    best = {sentences[0]: parse("F tree"), sentences[1]: parse("G pear"),
            sentences[2]: parse("F apple")}
    for sentence, formula in pairs:  # the long command (3 connectives) is never a part
        assert sentences[3] not in sentence and parse("G tree") not in formula.children
        head, tail = formula.children
        assert best[sentence[: sentence.index(" and " if formula.op == "&" else " or ")]] \
            == head
        assert sentence.endswith(next(s for s, f in best.items() if f == tail))
        assert len(sentence.split()) <= max(len(s.split()) for s in sentences)
    assert pairs == recombined(memory, sentences, cfg, torch.Generator().manual_seed(0), long)
