"""The oracle finds the shortest satisfying sequence: checked against exhaustive enumeration of
all action sequences (traces judged by the direct LTL_f semantics, not by the DFA)."""

import itertools
import random

import pytest
import torch

from ltl_torchrl.data.grammar import MACHINE_GRAMMAR
from ltl_torchrl.data.oracle import Solution, optimal_actions, solve, solve_batch
from ltl_torchrl.data.product import TransitionCache
from ltl_torchrl.data.replay import replay_actions
from ltl_torchrl.envs import world as W
from ltl_torchrl.envs.actions import action_ids, pad_actions
from ltl_torchrl.envs.layout import sample_layout
from ltl_torchrl.envs.maps import Map, layout_to_maps, maps_to_layout
from ltl_torchrl.ltl import ACTIONS, BASE_ATOMS, PROPOSITIONS, accepts, ground, parse


def exhaustive_min_length(formula, m, max_depth, prefix=()):
    """Smallest d <= max_depth such that some sequence of d actions from map ``m`` (after the
    actions ``prefix``) gives a trace (steps 0..len(prefix) + d) satisfying ``formula``; None if
    there is none. Plain enumeration of all 5**d sequences, stepped with the world functions,
    judged by ``ltl.accepts``."""
    grid, agent, facing = maps_to_layout([m])
    for d in range(max_depth + 1):
        seqs = [tuple(prefix) + s for s in itertools.product(range(len(ACTIONS)), repeat=d)]
        n = len(seqs)
        world, obs = W.start(grid.expand(n, -1, -1), agent.expand(n, -1), facing.expand(n))
        steps = [obs.propositions]
        for t in range(len(prefix) + d):
            world, obs = W.step(world, torch.tensor([s[t] for s in seqs], dtype=torch.int64))
            steps.append(obs.propositions)
        props = torch.stack(steps, 1).tolist()  # [n, d + 1, 12]
        for row in props:
            trace = [{p for p, v in zip(PROPOSITIONS, step, strict=True) if v} for step in row]
            if accepts(formula, trace):
                return d
    return None


# Hand-built maps close to the goal: (formula, map)
HAND = [
    ("F apple", Map(agent=(3, 3), facing="down", objects={"apple": (1, 3)})),
    ("F apple", Map(agent=(3, 3), facing="up", objects={"apple": (2, 3)})),
    ("F apple", Map(agent=(3, 3), facing="left", objects={"apple": (2, 4), "tree": (2, 3)})),
    ("F tree", Map(agent=(3, 3), facing="down", objects={"tree": (0, 3)})),
    (
        "F (apple & orange)",
        Map(agent=(3, 3), facing="down", objects={"apple": (3, 4), "orange": (3, 2)}),
    ),
    (
        "F flag & F house",
        Map(agent=(3, 3), facing="down", objects={"flag": (1, 2), "house": (5, 4)}),
    ),
    (
        "F flag & F house",
        Map(agent=(3, 3), facing="down", objects={"flag": (1, 1), "house": (5, 5)}),
    ),
    ("G F pear", Map(agent=(0, 0), facing="up", objects={"pear": (0, 2)})),
    ("F G (tree & flag)", Map(agent=(4, 0), facing="up", objects={"tree": (1, 1), "flag": (3, 2)})),
    ("F G (tree & flag)", Map(agent=(3, 0), facing="up", objects={"tree": (1, 1), "flag": (5, 1)})),
    ("G tree & F apple", Map(agent=(3, 3), facing="up", objects={"tree": (4, 4), "apple": (2, 4)})),
    ("G tree & F apple", Map(agent=(3, 3), facing="up", objects={"tree": (4, 4), "apple": (1, 3)})),
    ("G apple", Map(agent=(3, 3), facing="up", objects={"apple": (1, 3)})),  # dead at step 0
    ("tree U flag", Map(agent=(3, 3), facing="right", objects={"tree": (2, 2), "flag": (3, 6)})),
    ("pear U flag", Map(agent=(3, 3), facing="right", objects={"pear": (3, 4), "flag": (3, 6)})),
    (
        "G F (tree & orange) | F G apple",
        Map(
            agent=(2, 2), facing="down", objects={"tree": (0, 0), "orange": (1, 0), "apple": (5, 5)}
        ),
    ),
    (
        "F orange & G (pear | house)",
        Map(
            agent=(3, 3), facing="down", objects={"orange": (5, 3), "house": (4, 4), "pear": (6, 6)}
        ),
    ),
]


@pytest.mark.parametrize("text,m", HAND, ids=[f"{t} @{m.agent}" for t, m in HAND])
def test_oracle_matches_exhaustive_search_on_hand_built_maps(text, m):
    formula = ground(parse(text))
    want = exhaustive_min_length(formula, m, 5)
    got = solve(formula, m, torch.Generator().manual_seed(0), horizon=5)
    if want is None:
        assert got is None
        return
    assert got is not None and len(got.actions) == want
    assert got.at_start == (want == 0)
    check_solution(formula, m, got)


def check_solution(formula, m, sol: Solution):
    assert len(sol.trace) == len(sol.actions) + 1
    assert sol.trace == replay_actions(m, sol.actions)  # the trace is what the world shows
    assert accepts(formula, [set(s) for s in sol.trace])
    if not sol.at_start:
        assert not accepts(formula, [set(sol.trace[0])])


def test_oracle_matches_exhaustive_search_on_random_problems():
    """Grammar formulas on random maps (docs/spec.md §2.5 sampling): with horizon 4 the oracle and
    the 4-step exhaustive search agree on existence and length, for every problem."""
    rng = random.Random(7)
    formulas = [ground(parse(MACHINE_GRAMMAR.sample(rng).formula)) for _ in range(48)]
    required = torch.tensor([[a in f.atoms() for a in BASE_ATOMS] for f in formulas])
    layout = sample_layout(len(formulas), torch.Generator().manual_seed(3), required=required)
    maps = layout_to_maps(*layout)
    got = solve_batch(formulas, layout, torch.Generator().manual_seed(0), horizon=4)
    found = 0
    for f, m, sol in zip(formulas, maps, got, strict=True):
        want = exhaustive_min_length(f, m, 4)
        assert (None if sol is None else len(sol.actions)) == want, (str(f), m)
        if sol is not None:
            found += want > 0
            check_solution(f, m, sol)
    assert found >= 8  # the sample exercises real searches, not only step-0 answers


def test_optimal_actions_match_exhaustive_search_after_a_prefix():
    """The DAgger labels: after 0-2 random actions, the oracle's set of optimal next actions and
    its distance agree with exhaustive search over the 4 steps left, for every problem."""
    rng = random.Random(5)
    formulas = [ground(parse(MACHINE_GRAMMAR.sample(rng).formula)) for _ in range(32)]
    required = torch.tensor([[a in f.atoms() for a in BASE_ATOMS] for f in formulas])
    layout = sample_layout(len(formulas), torch.Generator().manual_seed(4), required=required)
    maps = layout_to_maps(*layout)
    prefixes = [[rng.randrange(len(ACTIONS)) for _ in range(rng.randrange(3))] for _ in formulas]
    lengths = torch.tensor([len(p) + 1 for p in prefixes])
    actions = pad_actions([p + [0] for p in prefixes])
    optimal, distance = optimal_actions(formulas, layout, actions, lengths, horizon=6)
    searched = 0
    for i, (f, m, pre) in enumerate(zip(formulas, maps, prefixes, strict=True)):
        t, left = len(pre), 6 - len(pre)
        d = exhaustive_min_length(f, m, left, pre)
        assert int(distance[i, t]) == (d or 0), (str(f), m, pre)
        want = set()
        if d:
            want = {a for a in range(len(ACTIONS))
                    if exhaustive_min_length(f, m, d - 1, pre + [a]) == d - 1}
            searched += 1
        assert set(optimal[i, t].nonzero()[:, 0].tolist()) == want, (str(f), m, pre)
        assert not optimal[i, t + 1:].any() and not distance[i, t + 1:].any()
    assert searched >= 8


def test_optimal_actions_hold_the_oracles_own_first_action():
    """Along an oracle demonstration every action taken is optimal and the distance counts
    down to the end."""
    m = Map(agent=(3, 3), facing="down", objects={"apple": (1, 1), "tree": (5, 5)})
    f = ground(parse("F apple & F tree"))
    sol = solve(f, m, torch.Generator().manual_seed(0))
    k = len(sol.actions)
    optimal, distance = optimal_actions([f], [m], pad_actions([sol.actions]), torch.tensor([k]))
    taken = torch.tensor(action_ids(sol.actions))
    assert optimal[0, torch.arange(k), taken].all()
    assert distance[0].tolist() == list(range(k, 0, -1))
    assert optimal[0, 0].sum() > 1  # a tie between first moves is pooled, not broken


def test_negation_and_next_formulas_match_exhaustive_search():
    """Formulas outside the positive fragment use the whole-formula DFA (no decomposition)."""
    cases = [
        (
            "F apple & G !tree",
            Map(agent=(3, 3), facing="down", objects={"apple": (1, 3), "tree": (2, 2)}),
        ),
        (
            "!apple U flag",
            Map(agent=(3, 3), facing="down", objects={"apple": (3, 4), "flag": (5, 3)}),
        ),
        (
            "F (apple & X orange)",
            Map(agent=(3, 3), facing="up", objects={"apple": (2, 3), "orange": (4, 3)}),
        ),
    ]
    for text, m in cases:
        f = ground(parse(text))
        want = exhaustive_min_length(f, m, 4)
        got = solve(f, m, torch.Generator().manual_seed(1), horizon=4)
        assert (None if got is None else len(got.actions)) == want, text
        if got is not None:
            check_solution(f, m, got)


def test_long_solution_within_the_horizon():
    m = Map(agent=(0, 0), facing="up", objects={"apple": (6, 6), "pear": (0, 6)})
    f = ground(parse("F (apple & pear)"))
    sol = solve(f, m, torch.Generator().manual_seed(0))
    # 5 x right, use (the pear), right, 5 x down (the last one faces the apple), use: 13
    assert sol is not None and len(sol.actions) == 13
    check_solution(f, m, sol)
    assert solve(f, m, torch.Generator().manual_seed(0), horizon=len(sol.actions) - 1) is None


def test_start_and_impossible_cases():
    near_tree = Map(agent=(3, 3), facing="down", objects={"tree": (2, 2)})
    sol = solve(ground(parse("F tree")), near_tree)
    assert sol == Solution([], [["tree", "closer_tree"]], at_start=True)
    no_apple = Map(agent=(3, 3), facing="down", objects={"tree": (2, 2)})
    assert solve(ground(parse("F apple")), no_apple) is None
    # grounded safety on a map without its object is dead at step 0 (closer_pear is false)
    assert solve(ground(parse("G pear")), Map(agent=(3, 3), objects={"apple": (3, 4)})) is None
    # ... and feasible when the object is there: face it (blocked move), then pick it up
    sol = solve(ground(parse("G apple")), Map(agent=(3, 3), facing="up", objects={"apple": (3, 4)}))
    assert sol.actions == ["right", "use"]


def test_ties_are_broken_at_random_but_reproducibly():
    m = Map(agent=(3, 3), facing="down", objects={"apple": (1, 1)})  # many shortest paths
    f = ground(parse("F apple"))
    runs = [tuple(solve(f, m, torch.Generator().manual_seed(s)).actions) for s in range(12)]
    assert len({len(r) for r in runs}) == 1 and len(set(runs)) > 1
    again = tuple(solve(f, m, torch.Generator().manual_seed(5)).actions)
    assert again == runs[5]


def test_batch_equals_one_by_one_and_cache_reuse():
    rng = random.Random(11)
    formulas = [ground(parse(MACHINE_GRAMMAR.sample(rng).formula)) for _ in range(30)]
    required = torch.tensor([[a in f.atoms() for a in BASE_ATOMS] for f in formulas])
    layout = sample_layout(len(formulas), torch.Generator().manual_seed(2), required=required)
    maps = layout_to_maps(*layout)
    cache, stats = TransitionCache(), {}
    batched = solve_batch(
        formulas, maps, torch.Generator().manual_seed(0), cache=cache, stats=stats
    )
    assert stats["expanded"] > 0 and stats["dfa_misses"] > 0
    again = solve_batch(
        formulas, layout, torch.Generator().manual_seed(0), cache=cache, stats=stats
    )
    assert again == batched  # a warm cache changes nothing
    for f, m, b in zip(formulas, maps, batched, strict=True):
        one = solve(f, m, torch.Generator().manual_seed(0))
        assert (one is None) == (b is None)
        if one is not None:
            assert len(one.actions) == len(b.actions) and one.at_start == b.at_start


def test_rejects_unobservable_propositions():
    with pytest.raises(ValueError, match="does not observe"):
        solve(parse("F holding", atoms=None), Map(agent=(0, 0)))
