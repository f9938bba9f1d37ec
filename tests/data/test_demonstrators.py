"""The demonstrator rewards: the rational and maximum-entropy likelihoods against exhaustive
enumeration of action sequences (traces judged by the direct LTL_f semantics, not the DFA)."""

import itertools
import math

import pytest
import torch

from ltl_torchrl.data.demonstrators import MaxEntScorer, RationalScorer, count_episodes
from ltl_torchrl.envs import world as W
from ltl_torchrl.envs.maps import Map, maps_to_layout
from ltl_torchrl.ltl import ACTIONS, PROPOSITIONS, accepts, ground, parse

EPS = 0.01
# apple two steps up, tree further down-right
M = Map(agent=(3, 3), facing="down", objects={"apple": (1, 3), "tree": (6, 6), "flag": (3, 0)})


def traces(m: Map, seqs: list[tuple[int, ...]]) -> list[list[set[str]]]:
    """The traces (steps 0..len) of every action sequence from ``m``, all of one length."""
    n, length = len(seqs), len(seqs[0])
    grid, agent, facing = maps_to_layout([m])
    world, obs = W.start(grid.expand(n, -1, -1), agent.expand(n, -1), facing.expand(n))
    steps = [obs.propositions]
    for t in range(length):
        world, obs = W.step(world, torch.tensor([s[t] for s in seqs], dtype=torch.int64))
        steps.append(obs.propositions)
    props = torch.stack(steps, 1).tolist()
    return [[{p for p, v in zip(PROPOSITIONS, step, strict=True) if v} for step in row]
            for row in props]


def first_accept(formula, trace) -> int | None:
    return next((t for t in range(1, len(trace) + 1) if accepts(formula, trace[:t])), None)


def brute_count(formula, m: Map, horizon: int) -> int:
    """Action sequences of at most ``horizon`` steps that end at their first acceptance."""
    g = ground(formula)
    if first_accept(g, traces(m, [()])[0][:1]) == 1:
        return 1
    total = 0
    for d in range(1, horizon + 1):
        seqs = list(itertools.product(range(len(ACTIONS)), repeat=d))
        total += sum(first_accept(g, tr) == d + 1 for tr in traces(m, seqs))
    return total


def brute_rational(formula, m: Map, actions: list[str]) -> float:
    """``exp`` of the mean log-likelihood per step of the rational demonstrator, by
    enumerating the continuations from every state of the demonstration."""
    g = ground(formula)
    acts = [ACTIONS.index(a) for a in actions]
    logp = 0.0
    for t in range(len(acts)):
        prefix = tuple(acts[:t])
        best, first = None, set()
        held = first_accept(g, traces(m, [prefix])[0]) is not None
        for d in range(1, W.HORIZON - t + 1) if not held else ():
            seqs = [prefix + s for s in itertools.product(range(len(ACTIONS)), repeat=d)]
            hits = {s[t] for s, tr in zip(seqs, traces(m, seqs), strict=True)
                    if accepts(g, tr)}
            if hits:
                best, first = d, hits
                break
            if d >= len(acts) - t:  # the demonstration itself is a continuation
                break
        p = EPS / 5 + ((1 - EPS) / len(first) if acts[t] in first else 0.0)
        logp += math.log(p)
        assert best is None or best <= len(acts) - t
    return math.exp(logp / len(acts))


@pytest.mark.parametrize("scorer", [RationalScorer, MaxEntScorer])
def test_conjunction_explains_a_tour_better_than_a_disjunction(scorer):
    demo = (M, ["up", "use", "left", "left"])  # the apple, then next to the flag
    s = scorer([[demo]], epsilon=EPS)
    conj, disj = s([0, 0], [parse("F apple & F flag"), parse("apple | flag")]).tolist()
    assert conj > 2 * disj


def test_an_off_optimal_step_costs_the_epsilon_factor():
    f = parse("F apple")
    s = RationalScorer([[(M, ["up", "use"])], [(M, ["left", "right", "up", "use"])]],
                       epsilon=EPS)
    direct, detour = s([0, 1], [f, f]).tolist()
    # 4 steps: 1 wasted (left), 1 that only undoes it (right: one of the shortest then), 2 as
    # before; the direct walk's steps are optimal and unique
    assert direct == pytest.approx(1 - EPS + EPS / 5, rel=1e-5)
    log_detour = 4 * math.log(detour)
    log_direct = 2 * math.log(direct)
    assert log_detour - log_direct == pytest.approx(
        math.log(EPS / 5) + math.log((1 - EPS) / 1 + EPS / 5), abs=0.05)


@pytest.mark.parametrize("formula,horizon", [("F apple", 4), ("F apple | F flag", 4),
                                              ("G flag", 3), ("F (apple & F flag)", 5)])
def test_maxent_count_matches_enumeration(formula, horizon):
    f = parse(formula)
    got = count_episodes([ground(f)], [M], torch.tensor([horizon]))
    assert got.item() == brute_count(f, M, horizon)


@pytest.mark.parametrize("formula,actions", [
    ("F apple", ["up", "use"]),
    ("F apple", ["left", "up", "up", "right", "use"]),
    ("F apple | F flag", ["up", "use"]),
    ("F flag", ["left", "left"]),
    ("G flag", ["left", "down"]),
])
def test_rational_matches_enumeration(formula, actions):
    s = RationalScorer([[(M, actions)]], epsilon=EPS)
    assert s([0], [parse(formula)]).item() == pytest.approx(
        brute_rational(parse(formula), M, actions), rel=1e-5)


@pytest.mark.parametrize("scorer", [RationalScorer, MaxEntScorer])
def test_batched_scores_equal_one_pair_at_a_time(scorer):
    other = Map(agent=(0, 0), facing="right", objects={"pear": (0, 2), "house": (4, 4)})
    demos = [[(M, ["up", "use"]), (M, ["left", "up", "right", "use"])],
             [(other, ["right", "use"])]]
    formulas = [parse(f) for f in ("F apple", "G F apple", "F pear", "F pear & F house",
                                   "pear | house")]
    pairs = [(c, f) for c in (0, 1) for f in formulas]
    s = scorer(demos, epsilon=EPS, max_rows=3)  # chunks cut through the pairs
    batched = s([c for c, _ in pairs], [f for _, f in pairs])
    single = torch.cat([scorer(demos, epsilon=EPS)([c], [f]) for c, f in pairs])
    torch.testing.assert_close(batched, single)


def test_bad_settings_are_refused():
    with pytest.raises(ValueError, match="epsilon"):
        RationalScorer([[]], epsilon=0.0)
    with pytest.raises(ValueError, match="slack"):
        MaxEntScorer([[]], slack=-1)


def test_docstring_examples():
    import doctest

    from ltl_torchrl.data import demonstrators

    assert doctest.testmod(demonstrators).failed == 0
