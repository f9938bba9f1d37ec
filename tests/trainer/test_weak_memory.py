"""The beam round of the IML memory: a parser's beam over the training commands, rewarded,
joins the memory — accepted formulas only, the truth among them when the parser reads it."""

import torch

from ltl_torchrl.data import generate
from ltl_torchrl.data.demonstrators import RationalScorer
from ltl_torchrl.envs.parse_env import FormulaRewards, accepts_all
from ltl_torchrl.losses.iml import PseudoGold
from ltl_torchrl.ltl import equivalent
from ltl_torchrl.models import load_parser
from ltl_torchrl.trainer.common import REPO_ROOT
from ltl_torchrl.trainer.weak_memory import beam_round


def test_beam_round_offers_the_parsers_accepted_beam_to_the_memory():
    torch.manual_seed(0)
    commands = generate(num_commands=30, demos=2, seed=3).splits["train"][:12]
    parser = load_parser(REPO_ROOT / "checkpoints" / "parser-supervised.pt")
    demos = [c.demos for c in commands]
    traces = [[d.trace for d in c.demos] for c in commands]
    rewards = FormulaRewards(traces, RationalScorer(demos))
    tokens, lengths = parser.tokenize([c.sentence for c in commands])
    memory = PseudoGold(size=4, keep=16)
    parser.train()
    counts = beam_round(memory, rewards, parser, tokens, lengths, width=5)
    assert counts["beamed"] == 5 * len(commands)
    assert 0 < counts["beam_added"] <= counts["beamed"]
    for c, slot in memory.memory.items():  # only formulas that accept every demonstration
        assert all(accepts_all(f, traces[c]) for f in slot)
    found = sum(any(equivalent(f, commands[c].parsed) for f in memory.memory.get(c, {}))
                for c in range(len(commands)))
    assert found >= 0.8 * len(commands)  # the supervised parser's beam holds the truth
    assert parser.training  # the beam ran in eval mode and gave the mode back
