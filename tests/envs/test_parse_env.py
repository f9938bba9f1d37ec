"""ParseEnv and FormulaRewards: rewards are the scorer's, acceptance short-circuits, the cache
never re-scores a (command, formula) pair, K formulas per command are a batch dimension."""

import pytest
import torch
from hypothesis import given, settings
from hypothesis import strategies as st
from tensordict import TensorDict
from torchrl.envs.utils import check_env_specs

from ltl_torchrl.envs.parse_env import FormulaRewards, ParseEnv, accepts_all, accepts_early
from ltl_torchrl.ltl import Atom, Formula, Vocabulary, accepts, ground, parse

APPLE = [set(), {"closer_apple"}, {"apple", "closer_apple"}]  # walk to the apple, take it
FLAG = [set(), {"flag", "closer_flag"}]
TRACES = [[APPLE, APPLE], [FLAG]]  # command 0: two demos, command 1: one
TOKENS = [[4, 5, 6, 2], [7, 2]]


class CountingScorer:
    """A deterministic fake planner score: depends on the command and the formula."""

    def __init__(self):
        self.calls, self.pairs = 0, []

    def __call__(self, commands, formulas):
        self.calls += 1
        self.pairs += list(zip(commands, formulas, strict=True))
        return torch.tensor([0.1 * (c + 1) + 0.01 * f.size
                             for c, f in zip(commands, formulas, strict=True)])


def ids(env, text):
    row = env.vocab.encode(parse(text))
    return row + [0] * (env.max_len + 1 - len(row))


def test_acceptance_uses_the_grounded_formula():
    assert accepts_all(parse("F apple"), [APPLE, APPLE])
    # grounded: G (closer_apple U apple); step 0 of APPLE has neither, so it fails there ...
    assert not accepts_all(parse("G apple"), [APPLE])
    # ... while a trace that approaches, then holds, passes (ungrounded G apple would not)
    assert accepts_all(parse("G apple"), [[{"closer_apple"}, {"apple"}]])
    assert not accepts_all(parse("F flag"), [APPLE])
    assert not accepts_all(parse("F apple"), [APPLE, FLAG])  # every demo must be accepted


FORMULAS = st.recursive(
    st.sampled_from([Atom("apple"), Atom("tree")]),
    lambda c: st.builds(lambda op, x: Formula(op, (x,)), st.sampled_from("!XFG"), c)
    | st.builds(lambda op, x, y: Formula(op, (x, y)), st.sampled_from("&|U"), c, c),
    max_leaves=5)
TRACES_ = st.lists(st.frozensets(st.sampled_from(["apple", "tree", "closer_apple",
                                                  "closer_tree"])), min_size=1, max_size=5)


@settings(max_examples=300, deadline=None)
@given(FORMULAS, TRACES_)
def test_accepted_early_means_a_proper_prefix_is_accepted(f, trace):
    g = ground(f)
    assert accepts_early(f, [trace]) == any(accepts(g, trace[:j]) for j in range(1, len(trace)))
    assert accepts_all(f, [trace]) == accepts(g, trace)


def test_early_factor_scales_formulas_a_demo_would_have_ended_on_earlier():
    # APPLE: step 1 approaches the apple, step 2 is next to it; "F closer_apple" already holds
    # at step 1, so an episode under it would have stopped there
    candidates = [parse("F apple"), parse("F closer_apple"), parse("F (apple & closer_apple)")]
    assert FormulaRewards(TRACES)([0] * 3, candidates).tolist() == [1.0, 1.0, 1.0]
    half = FormulaRewards(TRACES, CountingScorer(), early_factor=0.5)
    plain = FormulaRewards(TRACES, CountingScorer())
    assert half([0] * 3, candidates).tolist() == pytest.approx(
        [v * w for v, w in zip(plain([0] * 3, candidates).tolist(), [1, 0.5, 1], strict=True)])
    scorer = CountingScorer()
    strict = FormulaRewards(TRACES, scorer, early_factor=0.0)
    assert strict([0] * 3, candidates)[1] == 0.0 and scorer.pairs == [(0, candidates[0]),
                                                                    (0, candidates[2])]
    assert strict.accepted(0, candidates[1])  # still accepted (Exec), just not rewarded
    with pytest.raises(ValueError, match="early_factor"):
        FormulaRewards(TRACES, early_factor=1.5)


def test_size_decay_prefers_the_shorter_of_equally_scored_formulas():
    short, long = parse("F apple"), parse("F apple | F apple")
    plain = FormulaRewards(TRACES)
    assert plain([0, 0], [short, long]).tolist() == [1.0, 1.0]
    decayed = FormulaRewards(TRACES, size_decay=0.9)
    r = decayed([0, 0, 1], [short, long, short])
    assert r.tolist() == pytest.approx([0.9 ** short.size, 0.9 ** long.size, 0.0])
    assert r[0] > r[1]
    with pytest.raises(ValueError, match="size_decay"):
        FormulaRewards(TRACES, size_decay=0.0)


def test_reward_is_the_scorers_and_the_cache_avoids_rescoring():
    scorer = CountingScorer()
    rewards = FormulaRewards(TRACES, scorer)
    env = ParseEnv(TOKENS, rewards, max_len=8)
    td = env.reset(TensorDict(command=torch.tensor([0, 0, 1, 0]), batch_size=[4]))
    td["action"] = torch.tensor([ids(env, "F apple"), ids(env, "F apple"), ids(env, "F flag"),
                                 ids(env, "G F apple")])
    out = env.step(td)["next"]
    expected = scorer.__class__()([0, 1, 0], [parse("F apple"), parse("F flag"),
                                             parse("G F apple")]).tolist()
    assert out["reward"].view(-1).tolist() == pytest.approx(
        [expected[0], expected[0], expected[1], expected[2]])
    assert scorer.calls == 1 and len(scorer.pairs) == 3  # one batch, the duplicate once
    assert out["accepted"].all() and out["done"].all()
    env.step(td)
    assert scorer.calls == 1 and rewards.hits == 4  # all four answered from the cache
    # the same formula for another command is another pair: scored
    rewards([1], [parse("F apple")])
    assert scorer.calls == 1  # ... but rejected first (FLAG trace), so never sent


def test_rejected_formulas_short_circuit_to_zero_without_scoring():
    scorer = CountingScorer()
    rewards = FormulaRewards(TRACES, scorer)
    r = rewards([0, 0, 1], [parse("F flag"), parse("G pear"), parse("F apple")])
    assert r.tolist() == [0.0, 0.0, 0.0] and scorer.calls == 0
    r = rewards([0, 0], [parse("F flag"), None])
    assert r.tolist() == [0.0, 0.0] and scorer.calls == 0


def test_cache_off_rescores_and_without_scorer_acceptance_is_the_reward():
    scorer = CountingScorer()
    rewards = FormulaRewards(TRACES, scorer, cache=False)
    rewards([0], [parse("F apple")])
    rewards([0], [parse("F apple")])
    assert scorer.calls == 2
    rewards([0, 0], [parse("F apple"), parse("F apple")])  # no dedup either: every row scored
    assert scorer.calls == 3 and len(scorer.pairs) == 4
    assert FormulaRewards(TRACES)([0, 0], [parse("F apple"), parse("F flag")]).tolist() == [1, 0]


def test_k_formulas_per_command_share_the_command_and_random_actions_are_valid():
    env = ParseEnv(TOKENS * 3, FormulaRewards(TRACES * 3), max_len=10, batch_size=[3, 5],
                   seed=0)
    check_env_specs(env)
    td = env.reset()
    assert td["command"].shape == (3, 5)
    assert (td["command"] == td["command"][:, :1]).all()  # K samples of one command per row
    assert set(td["command"][:, 0].tolist()) <= set(range(6))
    td = env.rand_step(td)
    assert td["action"].shape == (3, 5, 11)
    formulas = env.formulas(td["action"])
    assert all(f is not None and f.size <= 10 for f in formulas)
    assert (td["next", "tokens"] == td["tokens"]).all()


def test_commands_come_in_shuffled_passes_and_partial_resets_keep_other_rows():
    env = ParseEnv(TOKENS * 2, FormulaRewards(TRACES * 2), batch_size=[2], seed=1)
    seen = []
    for _ in range(2):
        seen += env.reset()["command"].tolist()
    assert sorted(seen) == [0, 1, 2, 3]  # one pass over the 4 commands
    td = env.reset()
    keep = td["command"][1].item()
    td["_reset"] = torch.tensor([[True], [False]])
    out = env.reset(td)
    assert out["command"][1].item() == keep


def test_invalid_token_sequences_earn_zero():
    env = ParseEnv(TOKENS, FormulaRewards(TRACES), max_len=4)
    vocab = Vocabulary()
    td = env.reset(TensorDict(command=torch.tensor([0, 0, 0]), batch_size=[3]))
    amp = vocab.index["&"]
    td["action"] = torch.tensor([[3, amp, 2, 0, 0], [3, 3, 2, 0, 0], [0, 0, 0, 0, 0]])
    out = env.step(td)["next"]
    assert out["reward"].view(-1).tolist() == [0.0, 0.0, 0.0]
    assert not out["accepted"].any()
    assert env.formulas(td["action"]) == [None, None, None]
    # a formula longer than the budget is invalid too
    env5 = ParseEnv(TOKENS, FormulaRewards(TRACES), max_len=2)
    assert env5.formulas(torch.tensor([vocab.encode(parse("F G apple"))])) == [None]


def test_rejects_empty_commands():
    with pytest.raises(ValueError, match="at least one token"):
        ParseEnv([[4, 2], []], FormulaRewards(TRACES))
