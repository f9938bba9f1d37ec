"""score (teacher-forced demo log-probs) and rollout (task execution) of the planner."""

import random

import pytest
import torch

from ltl_torchrl.envs import Map, world
from ltl_torchrl.envs.maps import layout_to_maps
from ltl_torchrl.ltl import accepts, ground, parse, sample_mixed
from ltl_torchrl.ltl.symbols import ACTIONS
from ltl_torchrl.models import (
    CompositionalPlanner,
    make_planner_actor_critic,
    planner_formulas,
    rollout,
    score,
)


def planner(seed=0, **kw):
    torch.manual_seed(seed)
    net = CompositionalPlanner(**kw)
    with torch.no_grad():
        net.actor.weight.normal_(0.0, 0.5)  # a policy far from uniform
    return net


def random_maps(n, seed=0):
    grid, agent, facing = world.sample_layout(n, torch.Generator().manual_seed(seed),
                                              place_prob=0.6)
    return layout_to_maps(grid, agent, facing)


@pytest.mark.parametrize("memory", [0, 16], ids=["window", "memory"])
def test_score_equals_log_probs_of_a_sampled_rollout(memory):
    """Also with the memory input: ``score`` replays it as the env builds it in ``rollout``."""
    net = planner(memory_hidden=memory)
    if memory:
        with torch.no_grad():
            net.memory_encoder.weight.normal_(0.0, 0.5)
    rng = random.Random(0)
    forms = [sample_mixed(rng)[1] for _ in range(24)]
    maps = random_maps(len(forms))
    run = rollout(net, forms, maps, greedy=False, generator=torch.Generator().manual_seed(1))
    lengths = [len(a) for a in run["actions"]]
    assert len(set(lengths)) > 2  # episodes end at different steps
    got = score(net, forms, maps, run["actions"])
    for g, lp, a in zip(got, run["log_probs"], run["actions"], strict=True):
        assert g.shape == (len(a),)
        torch.testing.assert_close(g, lp, atol=1e-5, rtol=1e-5)


def test_score_batched_equals_alone_and_grounds_its_input():
    net = planner(1)
    maps = random_maps(3, seed=2)
    demos = [["up", "use", "left"], [0, 1], ["use"] * 6]
    forms = ["F apple", "G (apple | tree) & F flag", "apple U tree"]
    together = score(net, forms, maps, demos)
    for i in range(3):
        alone = score(net, [forms[i]], [maps[i]], [demos[i]])[0]
        torch.testing.assert_close(together[i], alone, atol=1e-5, rtol=1e-5)
    pre = score(net, [ground(parse(f)) for f in forms], maps, demos)
    for a, b in zip(together, pre, strict=True):
        torch.testing.assert_close(a, b)
    assert planner_formulas(["F apple"])[0] == parse("F (closer_apple U apple)")
    assert planner_formulas(["F apple"], grounded=True)[0] == parse("F apple")
    # an actor-critic wrapper is accepted, map JSON too
    ac = make_planner_actor_critic(net, max_nodes=16)
    wrapped = score(ac, forms[:1], [maps[0].to_json()], demos[:1])
    torch.testing.assert_close(wrapped[0], together[0])


def test_score_is_differentiable_on_request():
    net = planner(2)
    m = random_maps(1, seed=3)
    (lp,) = score(net, ["F pear"], m, [["down", "use"]], grad=True)
    lp.sum().backward()
    assert net.obs_weight.grad is not None and net.obs_weight.grad.abs().sum() > 0
    (lp,) = score(net, ["F pear"], m, [["down", "use"]])
    assert not lp.requires_grad


def always(action):
    """A planner whose policy puts (almost) all mass on one action."""
    net = CompositionalPlanner()
    with torch.no_grad():
        net.actor.weight.zero_()
        net.actor.bias.fill_(-20.0)
        net.actor.bias[ACTIONS.index(action)] = 20.0
    return net


def test_rollout_task_semantics():
    # the robot faces an apple: "use" picks it up at step 1
    m = Map(agent=(2, 3), facing="up", objects={"apple": (1, 3), "tree": (5, 5)})
    net = always("use")
    run = rollout(net, ["F apple", "G flag", "F house", "F tree"], [m] * 4, horizon=5)
    assert run["success"].tolist() == [True, False, False, False]
    assert run["actions"][0] == [ACTIONS.index("use")]
    assert "apple" in run["traces"][0][1] and "apple" not in run["traces"][0][0]
    assert run["actions"][1] == []  # G (closer_flag U flag) is false at step 0: dead
    assert len(run["actions"][2]) == 5 and len(run["traces"][2]) == 6  # horizon
    for f, trace, ok in zip(run["formulas"], run["traces"], run["success"], strict=True):
        assert accepts(f, trace) == ok.item()


def test_greedy_rollout_takes_the_argmax():
    net = planner(3)
    rng = random.Random(4)
    forms = [sample_mixed(rng)[1] for _ in range(8)]
    maps = random_maps(8, seed=5)
    run = rollout(net, forms, maps, greedy=True)
    lp = score(net, forms, maps, run["actions"])
    for a, g in zip(run["actions"], lp, strict=True):
        if a:  # the greedy action has the largest log-prob: it is at least log(1/5)
            assert (g >= torch.log(torch.tensor(0.2)) - 1e-6).all()
