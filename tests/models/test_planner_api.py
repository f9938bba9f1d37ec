"""score (teacher-forced demo log-probs) and rollout (task execution) of the planner."""

import random

import pytest
import torch

from ltl_torchrl.envs import Map
from ltl_torchrl.envs.formula_tensors import FORMULA_KEY, tree_tensors
from ltl_torchrl.envs.layout import sample_layout
from ltl_torchrl.envs.maps import layout_to_maps
from ltl_torchrl.envs.task import CraftTaskEnv
from ltl_torchrl.ltl import DFA, accepts, ground, parse, sample_mixed
from ltl_torchrl.ltl.symbols import ACTIONS, PROPOSITIONS
from ltl_torchrl.models import (
    CompositionalPlanner,
    make_planner_actor_critic,
    planner_formulas,
    rollout,
    score,
)
from ltl_torchrl.models.planner_arch import MEMORY_KEY, OBS_KEYS, TREE_FIELDS, flatten_observation


def planner(seed=0, **kw):
    torch.manual_seed(seed)
    net = CompositionalPlanner(**kw)
    with torch.no_grad():
        net.actor.weight.normal_(0.0, 0.5)  # a policy far from uniform
    return net


def random_maps(n, seed=0):
    grid, agent, facing = sample_layout(n, torch.Generator().manual_seed(seed),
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


def step_loop(net, forms, maps, greedy, generator, horizon=20):
    """The reference: ``env.step`` on every row until all are done, step 0 read by the DFA."""
    forms = planner_formulas(forms)
    env = CraftTaskEnv(ground=False, horizon=horizon, seed=0, memory=net.uses_memory)
    td = env.reset(maps=maps, formulas=forms)
    n = len(forms)
    success, active = torch.zeros(n, dtype=torch.bool), torch.ones(n, dtype=torch.bool)
    for i, (f, p) in enumerate(zip(forms, td["propositions"].tolist(), strict=True)):
        dfa = DFA(f)
        state = dfa.step(dfa.initial, dfa.letter_from_vector(p))
        success[i], active[i] = dfa.accepting(state), not (dfa.accepting(state) or dfa.dead(state))
    tree = tree_tensors(forms, max(f.size for f in forms))[FORMULA_KEY]
    sched = net.schedule(*(tree[k] for k in TREE_FIELDS))
    lengths, props, acts, logps = torch.zeros(n, dtype=torch.int64), [td["propositions"]], [], []
    hidden = out = None
    with torch.no_grad():
        while bool(active.any()) and len(acts) < horizon:
            obs = flatten_observation(*(td[k] for k in OBS_KEYS),
                                      td[MEMORY_KEY] if net.uses_memory else None)
            emb, hidden, out = net.step(obs, sched, hidden, out)
            logp = torch.log_softmax(net.actor(emb), -1)
            a = (logp.argmax(-1) if greedy
                 else torch.multinomial(logp.exp(), 1, generator=generator).squeeze(-1))
            td["action"] = a
            td = env.step(td)["next"]
            acts.append(a)
            logps.append(logp.gather(-1, a.unsqueeze(-1)).squeeze(-1))
            props.append(td["propositions"])
            lengths += active
            success |= active & (td["reward"].reshape(n) > 0)
            active &= ~td["done"].reshape(n)
    props = torch.stack(props, 1)
    acts, logps = torch.stack(acts, 1), torch.stack(logps, 1)
    return {"actions": [acts[i, :k].tolist() for i, k in enumerate(lengths.tolist())],
            "log_probs": [logps[i, :k] for i, k in enumerate(lengths.tolist())],
            "props": [props[i, :k + 1] for i, k in enumerate(lengths.tolist())],
            "success": success}


@pytest.mark.parametrize("memory", [0, 16], ids=["window", "memory"])
@pytest.mark.parametrize("greedy", [True, False], ids=["greedy", "sampled"])
def test_rollout_through_env_rollout_equals_a_step_loop(memory, greedy):
    """``rollout`` (``env.rollout`` with partial steps) gives exactly the actions,
    log-probabilities, traces and verdicts of the loop it replaced, which steps every row until
    all are done and reads step 0 with the DFA, and draws the same samples; rows decided at
    step 0 (``G flag``: dead, ``tree | !tree``: satisfied) included."""
    net = planner(5, memory_hidden=memory)
    rng = random.Random(6)
    forms = [sample_mixed(rng)[1] for _ in range(40)] + ["G flag", "tree | !tree"]
    maps = random_maps(len(forms), seed=7)
    got = rollout(net, forms, maps, greedy=greedy, generator=torch.Generator().manual_seed(8))
    ref = step_loop(net, forms, maps, greedy, torch.Generator().manual_seed(8))
    assert got["actions"] == ref["actions"]
    assert torch.equal(got["success"], ref["success"])
    assert [] in got["actions"] and len(set(map(len, got["actions"]))) > 3
    for lp, lp_ref, trace, props in zip(got["log_probs"], ref["log_probs"], got["traces"],
                                        ref["props"], strict=True):
        assert torch.equal(lp, lp_ref)
        assert trace == [frozenset(p for p, v in zip(PROPOSITIONS, row, strict=True) if v)
                         for row in props.tolist()]
