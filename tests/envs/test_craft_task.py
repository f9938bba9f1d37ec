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
    t = env.table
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
