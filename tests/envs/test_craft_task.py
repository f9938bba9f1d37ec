"""CraftTaskEnv: rewards and termination under a formula (docs/spec.md §2.7), redraws, the DFA
table."""

import random

import pytest
import torch
from torchrl.envs.utils import check_env_specs

from ltl_torchrl.envs import CraftTaskEnv, Map
from ltl_torchrl.envs.subgoals import TransitionTable
from ltl_torchrl.ltl import DFA, accepts, ground, parse, sample_mixed
from ltl_torchrl.ltl.symbols import ACTIONS, PROPOSITIONS

A = {name: i for i, name in enumerate(ACTIONS)}


def play(formula: str, m: Map, actions, **kwargs):
    env = CraftTaskEnv(**kwargs)
    td = env.reset(maps=[m], formulas=[parse(formula)])
    out = []
    for a in actions:
        td["action"] = torch.tensor([A[a]])
        td = env.step(td)["next"]
        out.append((td["reward"].item(), td["terminated"].item(), td["truncated"].item()))
    return out


def test_success_at_the_first_satisfying_step():
    m = Map(agent=(3, 3), facing="down", objects={"apple": (1, 3)})
    # up: closer_apple (the grounded `closer_apple U apple` is pending); use: apple held
    assert play("F apple", m, ["up", "use"]) == [(0.0, False, False), (1.0, True, False)]


def test_failure_when_the_formula_becomes_unsatisfiable():
    # step 0: the tree is adjacent (diagonal); down: no longer adjacent nor closer, G fails
    m = Map(agent=(3, 3), facing="down", objects={"tree": (2, 2), "apple": (6, 6)})
    assert play("G tree & F apple", m, ["down"]) == [(-1.0, True, False)]
    assert play("G tree & F apple", m, ["use", "left"]) == [(0.0, False, False)] * 2


def test_failure_at_the_horizon():
    m = Map(agent=(0, 0), facing="up", objects={"apple": (6, 6)})
    steps = play("F apple", m, ["use"] * 20)
    assert steps[:-1] == [(0.0, False, False)] * 19
    assert steps[-1] == (-1.0, True, True)  # terminated (task failed) and flagged a time-out
    assert play("F apple", m, ["use"] * 5, horizon=5)[-1] == (-1.0, True, True)
    # proven impossible at the horizon: a failure, not a time-out
    m = Map(agent=(3, 3), facing="down", objects={"tree": (2, 2), "apple": (6, 6)})
    assert play("G tree & F apple", m, ["down"], horizon=1) == [(-1.0, True, False)]


def test_sampled_starts_are_undecided_and_contain_the_named_objects():
    env = CraftTaskEnv(formulas=[parse("F flag")], batch_size=[300], seed=0)
    td = env.reset()
    flag = PROPOSITIONS.index("flag")
    assert not td["propositions"][:, flag].any()  # flag adjacent at step 0 = already satisfied
    assert ((td["world", "grid"].view(300, -1) == 4).sum(1) == 1).all()  # the flag is placed
    t = env._table
    assert not (t.accepting[td["dfa_state"]] | t.dead[td["dfa_state"]]).any()


def test_formulas_that_cannot_start_undecided():
    with pytest.raises(ValueError, match="undecided"):  # ungrounded: no item held at step 0
        CraftTaskEnv(formulas=[parse("G apple")], ground=False)
    # a sampler's hopeless formulas are skipped
    env = CraftTaskEnv(lambda rng: parse(rng.choice(["G apple", "G closer_pear", "F pear"])),
                       batch_size=[50], seed=0, ground=False)
    td = env.reset()
    assert {str(env.formulas[i]) for i in td["formula_id"].tolist()} == {"F pear"}


def test_registry_holds_the_given_and_the_grounded_formulas():
    fs = [parse("F apple"), parse("G F tree")]
    env = CraftTaskEnv(formulas=fs, batch_size=[64], seed=0)
    td = env.reset()
    ids = td["formula_id"].tolist()
    assert set(ids) == {0, 1}
    assert env.formulas == fs and env.task_formulas == [ground(f) for f in fs]
    assert env.register(parse("F apple")) == 0
    raw = CraftTaskEnv(formulas=fs, ground=False)
    assert raw.task_formulas == fs


@pytest.mark.parametrize("batch_size", [(), (4,)])
def test_check_env_specs(batch_size):
    check_env_specs(CraftTaskEnv(formulas=[parse("F apple & F tree")], batch_size=batch_size,
                                 seed=0))


def test_rewards_agree_with_direct_trace_evaluation():
    rng = random.Random(0)
    pool = [sample_mixed(rng)[1] for _ in range(40)]
    n = 48
    env = CraftTaskEnv(formulas=pool, batch_size=[n], seed=1)
    td = env.reset()
    traces = [[p] for p in td["propositions"].tolist()]
    g = torch.Generator().manual_seed(0)
    outcomes = {1.0: 0, -1.0: 0}
    for _ in range(80):
        td["action"] = torch.randint(0, 5, (n,), generator=g)
        ids = td["formula_id"].tolist()
        td, nxt = env.step_and_maybe_reset(td)
        props = td["next", "propositions"].tolist()
        rewards = td["next", "reward"].squeeze(-1).tolist()
        done = td["next", "done"].squeeze(-1).tolist()
        for i in range(n):
            traces[i].append(props[i])
            f = env.task_formulas[ids[i]]
            sets = [{p for p, v in zip(PROPOSITIONS, row, strict=True) if v} for row in traces[i]]
            assert not any(accepts(f, sets[: k + 1]) for k in range(len(sets) - 1))
            dfa = DFA(f)
            state = dfa.initial
            for s in sets:
                state = dfa.step(state, dfa.letter(s))
            if accepts(f, sets):
                expected = 1.0
            elif dfa.dead(state) or len(sets) == 21:
                expected = -1.0
            else:
                expected = 0.0
            assert rewards[i] == expected and done[i] == (expected != 0.0)
            if done[i]:
                outcomes[expected] += 1
                traces[i] = [nxt["propositions"][i].tolist()]
        td = nxt
    assert outcomes[1.0] > 5 and outcomes[-1.0] > 5


def test_partial_reset_keeps_the_other_rows_task():
    env = CraftTaskEnv(formulas=[parse("F apple"), parse("F tree | F pear")], batch_size=[6],
                       seed=0)
    td = env.reset()
    td["action"] = torch.zeros(6, dtype=torch.int64)
    td = env.step(td)["next"]
    before = td.clone()
    mask = torch.tensor([True, False, False, True, False, False])
    td["_reset"] = mask.unsqueeze(-1)
    out = env.reset(td, set_state=False)
    for key in ("formula_id", "dfa_state", ("world", "grid"), ("world", "steps")):
        assert torch.equal(out[key][~mask], before[key][~mask]), key
    assert (out["world", "steps"][mask] == 0).all()


def test_set_state_keeps_formula_ids():
    env = CraftTaskEnv(formulas=[parse("F apple"), parse("F house")], batch_size=[8], seed=0)
    td = env.reset()
    again = env.reset(td.select("world", "formula_id").clone(), set_state=True)
    assert torch.equal(again["formula_id"], td["formula_id"])
    assert torch.equal(again["dfa_state"], td["dfa_state"])


def test_transition_table_matches_the_dfa():
    f = ground(parse("(apple U tree) & F (pear | house)"))
    dfa = DFA(f)
    table = TransitionTable(torch.device("cpu"))
    table.add_formula(dfa)
    g = torch.Generator().manual_seed(0)
    n = 256
    props = torch.zeros(n, 12, dtype=torch.bool)
    state = table.initial[torch.zeros(n, dtype=torch.int64)]
    local = [dfa.initial] * n
    ids = torch.zeros(n, dtype=torch.int64)
    for _ in range(6):
        props = torch.rand(n, 12, generator=g) < 0.3
        state = table.step(state, table.letters(ids, props))
        local = [dfa.step(s, dfa.letter_from_vector(p)) for s, p in zip(local, props.tolist(),
                                                                       strict=True)]
        assert [table._local[s][1] for s in state.tolist()] == local
        assert table.accepting[state].tolist() == [dfa.accepting(s) for s in local]
        assert table.dead[state].tolist() == [dfa.dead(s) for s in local]
    prev = table.initial[ids]
    letters = table.letters(ids, props)
    first = table.step(prev, letters)
    filled = int((table.next[: table.size] >= 0).sum())
    assert torch.equal(table.step(prev, letters), first)  # warm: a pure gather
    assert int((table.next[: table.size] >= 0).sum()) == filled


# ------------------------------------------------------------------------ reward shaping
def _subgoals(formula: str) -> dict:
    from ltl_torchrl.envs.subgoals import subgoal_distances

    return subgoal_distances(DFA(ground(parse(formula))))


def test_subgoal_distances_on_hand_examples():
    from ltl_torchrl.ltl.symbols import BASE_ATOMS

    bit = {a: 1 << i for i, a in enumerate(BASE_ATOMS)}
    # F apple: one abstract step (pick the apple), whose target is the apple
    d = _subgoals("F apple")
    assert d[(0, 0)] == (1, bit["apple"])
    # a sequence of two items: two steps with nothing held (one new item per step), either
    # item first (holding the orange first, the apple step satisfies `apple & F orange`)
    d = _subgoals("F (apple & F orange)")
    assert d[(0, 0)] == (2, bit["apple"] | bit["orange"])
    held_apple = [v for (_, held), v in d.items() if held == 1]  # held bit 0 = the apple
    assert (1, bit["orange"]) in held_apple  # one step left, the orange
    assert all(v in ((1, bit["orange"]), (0, 0)) for v in held_apple)
    # two landmarks: at most one is next to the robot per abstract step
    assert _subgoals("F (flag & F house)")[(0, 0)] == (2, bit["flag"] | bit["house"])
    # an item and a landmark can be reached in the same step
    assert _subgoals("F apple & F flag")[(0, 0)] == (1, bit["apple"] | bit["flag"])
    # accepting states are at 0
    assert all(s == 0 for (q, _), (s, _) in _subgoals("F apple").items()
               if DFA(ground(parse("F apple"))).accepting(q))


def test_potential_on_a_hand_example():
    """F (apple & F orange): Φ = -c (steps left - 1 + distance to the nearest target / 14)."""
    m = Map(agent=(3, 3), facing="down", objects={"apple": (1, 3), "orange": (6, 6)})
    env = CraftTaskEnv(formulas=[parse("F (apple & F orange)")], shaping=2.0, seed=0)
    td = env.reset(maps=[m])
    phi = env.potential(td["dfa_state"], env.world_from_tensordict(td)).item()
    assert phi == pytest.approx(-2.0 * (1 + 2 / 14))  # two steps; the apple is 2 away
    td["action"] = torch.tensor([A["up"]])
    td = env.step(td)["next"]
    phi_up = env.potential(td["dfa_state"], env.world_from_tensordict(td)).item()
    assert phi_up == pytest.approx(-2.0 * (1 + 1 / 14))
    assert td["reward"].item() == pytest.approx(0.9 * phi_up - phi)
    assert td["task_reward"].item() == 0.0
    td["action"] = torch.tensor([A["use"]])  # apple held: one step left, the orange 4 + 3 away
    td = env.step(td)["next"]
    phi_use = env.potential(td["dfa_state"], env.world_from_tensordict(td)).item()
    assert phi_use == pytest.approx(-2.0 * (0 + 7 / 14))
    assert td["reward"].item() == pytest.approx(0.9 * phi_use - phi_up)


def _shaped_episode(actions, **kwargs):
    m = Map(agent=(3, 3), facing="down", objects={"apple": (1, 3), "orange": (6, 6)})
    env = CraftTaskEnv(formulas=[parse("F (apple & F orange)")], seed=0, **kwargs)
    td = env.reset(maps=[m])
    phi0 = env.potential(td["dfa_state"], env.world_from_tensordict(td)).item() \
        if env.shaping else 0.0
    shaped, task, ended = [], [], False
    for a in actions:
        td["action"] = torch.tensor([A[a]])
        td = env.step(td)["next"]
        shaped.append(td["reward"].item())
        task.append(td.get("task_reward", td["reward"]).item())
        ended = td["done"].item()
        if ended:
            break
    return shaped, task, phi0, ended


@pytest.mark.parametrize("actions", [
    ["up", "use", "down", "down", "down", "right", "right", "right", "down", "use"],  # success
    ["left"] * 20,  # a time-out
    ["up", "use", "right", "right", "right", "down"],  # undecided, cut short
])
def test_shaped_return_is_the_task_return_minus_the_start_potential(actions):
    """Ng et al.: Σ γ^t (r + γΦ' - Φ) = Σ γ^t r - Φ(s_0) when Φ = 0 after the episode ends."""
    gamma = 0.9
    shaped, task, phi0, ended = _shaped_episode(actions, shaping=1.5, shaping_gamma=gamma)
    plain, _, _, _ = _shaped_episode(actions)
    assert task == plain  # the unshaped reward is unchanged and written as task_reward
    ret = sum(gamma**t * r for t, r in enumerate(shaped))
    ret_task = sum(gamma**t * r for t, r in enumerate(task))
    assert phi0 < 0
    assert ended == (len(actions) != 6)  # success, time-out, cut short
    if ended:
        assert ret == pytest.approx(ret_task - phi0, abs=1e-5)
        assert task[-1] == (1.0 if len(actions) == 10 else -1.0)
    else:  # still running: the last potential is not zeroed
        assert ret != pytest.approx(ret_task - phi0, abs=1e-3)
    assert any(r != t for r, t in zip(shaped, task, strict=True))


def test_shaping_off_leaves_the_env_as_it_was():
    env = CraftTaskEnv(formulas=[parse("F apple")], batch_size=[4], seed=0)
    assert "task_reward" not in env.full_observation_spec.keys()
    assert env._table.subgoals.shape[0] == 64 and not env._table._subgoals[0]
    shaped = CraftTaskEnv(formulas=[parse("F apple")], batch_size=[4], seed=0, shaping=0.5)
    check_env_specs(shaped)
    td = shaped.rollout(20, break_when_any_done=False)
    plain = env.rollout(20, break_when_any_done=False)
    assert td["next", "task_reward"].shape == td["next", "reward"].shape
    assert set(td["next", "task_reward"].unique().tolist()) <= {-1.0, 0.0, 1.0}
    assert plain["next", "reward"].shape == td["next", "reward"].shape


def test_automaton_only_potential_ignores_distances():
    m = Map(agent=(3, 3), facing="down", objects={"apple": (1, 3), "orange": (6, 6)})
    env = CraftTaskEnv(formulas=[parse("F (apple & F orange)")], shaping=1.0,
                       shaping_world=False, seed=0)
    td = env.reset(maps=[m])
    assert env.potential(td["dfa_state"], env.world_from_tensordict(td)).item() == -1.0
    td["action"] = torch.tensor([A["up"]])
    td = env.step(td)["next"]
    assert td["reward"].item() == pytest.approx(0.9 * -1.0 + 1.0)


def test_value_form_potential_pays_nothing_along_a_shortest_path_and_less_elsewhere():
    """shaping_form="value": Φ = c γ^(cells to go); up (one cell closer) earns exactly 0."""
    m = Map(agent=(3, 3), facing="down", objects={"apple": (1, 3)})
    rewards = {}
    for first in ("up", "down", "use"):
        env = CraftTaskEnv(formulas=[parse("F apple")], shaping=0.5, shaping_form="value",
                           seed=0)
        td = env.reset(maps=[m])
        phi = env.potential(td["dfa_state"], env.world_from_tensordict(td)).item()
        assert phi == pytest.approx(0.5 * 0.9**2)  # the apple is 2 cells away
        td["action"] = torch.tensor([A[first]])
        td = env.step(td)["next"]
        rewards[first] = td["reward"].item()
    assert rewards["up"] == pytest.approx(0.0, abs=1e-6)
    assert rewards["use"] == pytest.approx(0.9 * 0.5 * 0.9**2 - 0.5 * 0.9**2)  # idle: < 0
    assert rewards["down"] == pytest.approx(0.9 * 0.5 * 0.9**3 - 0.5 * 0.9**2)  # away: less
    assert rewards["down"] < rewards["use"] < rewards["up"]
    with pytest.raises(ValueError, match="shaping_form"):
        CraftTaskEnv(formulas=[parse("F apple")], shaping=1.0, shaping_form="cubic")
