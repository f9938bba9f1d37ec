"""RewardShaping: potential-based shaping of CraftTaskEnv as a TorchRL transform — the subgoal
distances behind the potential, hand examples, Ng et al.'s return identity, the specs, resets,
and rewards identical to a reference of the shaping the env used to compute itself."""

import pytest
import torch
from tensordict import TensorDict
from torchrl.data.tensor_specs import Unbounded
from torchrl.envs import Compose, InitTracker, StepCounter, TransformedEnv
from torchrl.envs.utils import check_env_specs

from ltl_torchrl.envs import CraftTaskEnv, Map
from ltl_torchrl.envs.subgoals import subgoal_distances
from ltl_torchrl.envs.transforms import RewardShaping
from ltl_torchrl.ltl import DFA, ground, parse
from ltl_torchrl.ltl.symbols import ACTIONS, BASE_ATOMS

A = {name: i for i, name in enumerate(ACTIONS)}
FORMULAS = ["F (apple & F orange)", "F apple & F flag", "G !tree U house", "(F pear) & (F tree)",
            "apple U flag"]
HAND_MAP = Map(agent=(3, 3), facing="down", objects={"apple": (1, 3), "orange": (6, 6)})


def shaped_env(formulas, shaping, seed=0, batch_size=(), **kwargs) -> TransformedEnv:
    base = CraftTaskEnv(formulas=[parse(f) for f in formulas], seed=seed, batch_size=batch_size)
    return TransformedEnv(base, RewardShaping(shaping, **kwargs))


def potential(env: TransformedEnv, td) -> float:
    return env.transform.potential(td).item()


# ------------------------------------------------------------------------ subgoal distances
def _subgoals(formula: str) -> dict:
    return subgoal_distances(DFA(ground(parse(formula))))


def test_subgoal_distances_on_hand_examples():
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


# ------------------------------------------------------------------------ hand examples
def test_potential_on_a_hand_example():
    """F (apple & F orange): Φ = -c (steps left - 1 + distance to the nearest target / 14)."""
    env = shaped_env(["F (apple & F orange)"], 2.0)
    td = env.reset(maps=[HAND_MAP])
    phi = potential(env, td)
    assert phi == pytest.approx(-2.0 * (1 + 2 / 14))  # two steps; the apple is 2 away
    assert td["task_reward"].tolist() == [[0.0]]
    td["action"] = torch.tensor([A["up"]])
    td = env.step(td)["next"]
    phi_up = potential(env, td)
    assert phi_up == pytest.approx(-2.0 * (1 + 1 / 14))
    assert td["reward"].item() == pytest.approx(0.9 * phi_up - phi)
    assert td["task_reward"].item() == 0.0
    td["action"] = torch.tensor([A["use"]])  # apple held: one step left, the orange 4 + 3 away
    td = env.step(td)["next"]
    phi_use = potential(env, td)
    assert phi_use == pytest.approx(-2.0 * (0 + 7 / 14))
    assert td["reward"].item() == pytest.approx(0.9 * phi_use - phi_up)


def _shaped_episode(actions, shaping=None, gamma=0.9):
    formulas = [parse("F (apple & F orange)")]
    base = CraftTaskEnv(formulas=formulas, seed=0)
    env = base if shaping is None else TransformedEnv(base, RewardShaping(shaping, gamma=gamma))
    td = env.reset(maps=[HAND_MAP])
    phi0 = 0.0 if shaping is None else potential(env, td)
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
    shaped, task, phi0, ended = _shaped_episode(actions, shaping=1.5, gamma=gamma)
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


def test_automaton_only_potential_ignores_distances():
    env = shaped_env(["F (apple & F orange)"], 1.0, world=False)
    td = env.reset(maps=[HAND_MAP])
    assert potential(env, td) == -1.0
    td["action"] = torch.tensor([A["up"]])
    td = env.step(td)["next"]
    assert td["reward"].item() == pytest.approx(0.9 * -1.0 + 1.0)


def test_value_form_potential_pays_nothing_along_a_shortest_path_and_less_elsewhere():
    """form="value": Φ = c γ^(cells to go); up (one cell closer) earns exactly 0."""
    m = Map(agent=(3, 3), facing="down", objects={"apple": (1, 3)})
    rewards = {}
    for first in ("up", "down", "use"):
        env = shaped_env(["F apple"], 0.5, form="value")
        td = env.reset(maps=[m])
        assert potential(env, td) == pytest.approx(0.5 * 0.9**2)  # the apple is 2 cells away
        td["action"] = torch.tensor([A[first]])
        td = env.step(td)["next"]
        rewards[first] = td["reward"].item()
    assert rewards["up"] == pytest.approx(0.0, abs=1e-6)
    assert rewards["use"] == pytest.approx(0.9 * 0.5 * 0.9**2 - 0.5 * 0.9**2)  # idle: < 0
    assert rewards["down"] == pytest.approx(0.9 * 0.5 * 0.9**3 - 0.5 * 0.9**2)  # away: less
    assert rewards["down"] < rewards["use"] < rewards["up"]
    with pytest.raises(ValueError, match="form"):
        RewardShaping(1.0, form="cubic")


def test_needs_a_task_env():
    from ltl_torchrl.envs import CraftEnv

    env = TransformedEnv(CraftEnv(batch_size=[2], seed=0), RewardShaping(1.0))
    with pytest.raises(RuntimeError, match="CraftTaskEnv"):
        env.reset()


# ------------------------------------------------------------------------ specs and resets
@pytest.mark.parametrize("form", ["linear", "value"])
def test_specs_pass_check_env_specs(form):
    env = shaped_env(FORMULAS, 0.5, batch_size=[4], form=form)
    check_env_specs(env)
    assert isinstance(env.reward_spec, Unbounded) and env.reward_spec.shape == (4, 1)
    task = env.full_observation_spec["task_reward"]
    assert isinstance(task, Unbounded)
    assert (task.shape, task.dtype) == (env.reward_spec.shape, env.reward_spec.dtype)
    # among other transforms, as the training env (train/planner/utils.py:make_env) uses it
    env = TransformedEnv(env.base_env, Compose(RewardShaping(0.5, form=form), InitTracker(),
                                               StepCounter()))
    check_env_specs(env)


def test_the_plain_env_has_no_task_reward_nor_subgoal_rows():
    env = CraftTaskEnv(formulas=[parse("F apple")], batch_size=[4], seed=0)
    assert "task_reward" not in env.full_observation_spec.keys()
    assert not env.table.potentials  # the abstract search only runs under RewardShaping
    shaped = TransformedEnv(env, RewardShaping(0.5))
    td = shaped.rollout(20, break_when_any_done=False)
    assert env.table.potentials
    assert td["next", "task_reward"].shape == td["next", "reward"].shape == (4, 20, 1)
    assert set(td["next", "task_reward"].unique().tolist()) <= {-1.0, 0.0, 1.0}


def test_a_partial_reset_zeroes_only_the_reset_rows():
    env = shaped_env(["F (apple & F orange)"], 1.0, batch_size=[4])
    td = env.reset()
    td["action"] = torch.tensor([A["use"]] * 4)
    td = env.step(td)["next"]
    td["task_reward"] = torch.tensor([[1.0], [-1.0], [1.0], [-1.0]])  # marks to follow
    before = td.clone()
    mask = torch.tensor([[True], [False], [True], [False]])
    out = env.reset(td.set("_reset", mask))
    assert out["task_reward"].tolist() == [[0.0], [-1.0], [0.0], [-1.0]]
    assert torch.equal(out["dfa_state"][1::2], before["dfa_state"][1::2])
    assert (out["world", "steps"][::2] == 0).all()


def test_a_reset_with_new_tasks_shapes_as_a_fresh_transform():
    """The table cached at reset follows new tasks and a new parent: after
    ``reset(formulas=...)`` the rewards are bit for bit those of a transform built for them."""
    new = [parse("F (apple & F orange)"), parse("F orange")]
    env = shaped_env(["F apple"], 1.5, batch_size=[2])
    env.rollout(10, break_when_any_done=False)  # the old task's states fill the table first
    fresh = TransformedEnv(CraftTaskEnv(formulas=new, batch_size=[2], seed=0),
                           RewardShaping(1.5))
    runs = []
    for e in (env, fresh):
        td = e.reset(maps=[HAND_MAP, HAND_MAP], formulas=new)
        rewards, states = [], [td["dfa_state"]]
        for a, b in [("up", "down"), ("use", "right"), ("down", "right"), ("down", "use")]:
            td["action"] = torch.tensor([A[a], A[b]])
            td = e.step(td)["next"]
            rewards.append(td["reward"])
            states.append(td["dfa_state"])
        runs.append((torch.cat(rewards), torch.stack(states)))
    assert not torch.equal(runs[0][1], runs[1][1])  # other table rows: the cache is refreshed
    assert torch.equal(runs[0][0], runs[1][0])
    moved = TransformedEnv(fresh.base_env, env.transform.clone())  # the clone: env's cache
    td = fresh.reset(maps=[HAND_MAP, HAND_MAP], formulas=new)  # resets fresh's transform only
    assert torch.equal(moved.transform.potential(td), fresh.transform.potential(td))


# ------------------------------------------------------------------------ the old rewards
def _local_states(env, data):
    """``[N, T]`` local DFA states of the root and ``next`` rows of ``data``, by running each
    row's DFA on its trace (independent of the env's transition table)."""
    props, nprops = data["propositions"], data["next", "propositions"]
    steps, fid = data["world", "steps"], data["formula_id"]
    n, t_len = fid.shape
    dfas = {}
    root, nxt = torch.zeros(n, t_len, dtype=torch.int64), torch.zeros(n, t_len, dtype=torch.int64)

    def letter(dfa, p):
        return sum(1 << j for j, col in enumerate(dfa.prop_indices) if col >= 0 and p[col])

    for i in range(n):
        q = None
        for t in range(t_len):
            f = int(fid[i, t])
            dfa = dfas.setdefault(f, DFA(env.task_formulas[f]))
            if int(steps[i, t]) == 0:  # a (re)start: step 0 is read first
                q = dfa.step(dfa.initial, letter(dfa, props[i, t].tolist()))
            root[i, t] = q
            q = dfa.step(q, letter(dfa, nprops[i, t].tolist()))
            nxt[i, t] = q
    return root, nxt, dfas


def reference_rewards(env, data, c, gamma, world=True, form="linear"):
    """The shaped rewards ``[N, T, 1]`` as ``CraftTaskEnv(shaping=c, ...)._step`` computed them
    before the shaping became a transform (its ``potential`` and reward lines, on flat rows)."""
    root, nxt, dfas = _local_states(env, data)
    fid = data["formula_id"]
    subgoals = {f: subgoal_distances(d) for f, d in dfas.items()}

    def phi(local, node):
        inventory, distance = node["world", "inventory"], node["world", "distance"]
        held = ((inventory > 0).long() * torch.tensor([1, 2, 4])).sum(-1)
        steps = torch.zeros_like(local)
        targets = torch.zeros(*local.shape, 6, dtype=torch.bool)
        for i in range(local.shape[0]):
            for t in range(local.shape[1]):
                s, bits = subgoals[int(fid[i, t])].get((int(local[i, t]), int(held[i, t])),
                                                        (4, 0))
                steps[i, t] = s
                targets[i, t] = torch.tensor([bool(bits >> k & 1) for k in range(6)])
        # task_potential, then CraftTaskEnv.potential
        big = 14.0
        steps = steps.to(torch.float32)
        value = (steps - 1).clamp(min=0)
        if world:
            near = torch.where(targets, distance.to(torch.float32).clamp(max=big), big)
            frac = torch.where(targets.any(-1), near.amin(-1) / big, 0.0)
            value = value + torch.where(steps > 0, frac, 0.0)
        if form == "value":
            return c * gamma ** (14.0 * value)
        return -c * value

    before = phi(root, data)
    after = torch.where(data["next", "done"].squeeze(-1), 0.0, phi(nxt, data["next"]))
    reward = data["next", "task_reward"].squeeze(-1)
    return (reward + gamma * after - before)[..., None]


@pytest.mark.parametrize("kwargs, batch", [
    ({"coefficient": 1.5, "gamma": 0.9}, [12]),
    ({"coefficient": 0.5, "gamma": 0.8, "form": "value"}, [12]),
    ({"coefficient": 2.0, "gamma": 0.95, "world": False}, [12]),
    ({"coefficient": 3.0, "gamma": 0.9}, [3, 4]),  # two batch dims
])
def test_rewards_are_those_the_env_computed_before(kwargs, batch):
    plain = CraftTaskEnv(formulas=[parse(f) for f in FORMULAS], batch_size=batch, seed=3)
    torch.manual_seed(0)
    expected = plain.rollout(45, break_when_any_done=False)
    env = TransformedEnv(CraftTaskEnv(formulas=[parse(f) for f in FORMULAS], batch_size=batch,
                                      seed=3), RewardShaping(**kwargs))
    torch.manual_seed(0)
    data = env.rollout(45, break_when_any_done=False)
    assert data["next", "done"].sum() > 10  # several episodes per row: resets are covered
    # the transform changes the reward only: every other entry is the plain env's
    for key in expected.keys(True, True):
        if key != ("next", "reward"):
            assert torch.equal(data[key], expected[key]), key
    assert torch.equal(data["next", "task_reward"], expected["next", "reward"])
    flat = data.reshape(-1, data.shape[-1])
    ref = reference_rewards(env.base_env, flat, kwargs["coefficient"], kwargs["gamma"],
                            kwargs.get("world", True), kwargs.get("form", "linear"))
    assert torch.equal(flat["next", "reward"], ref)  # bit for bit
    assert not torch.equal(flat["next", "reward"], flat["next", "task_reward"])


def test_an_unbatched_env_shapes_any_input_batch():
    env = shaped_env(["F (apple & F orange)"], 2.0)  # batch_size () runs the input's batch
    td = env.reset(maps=[HAND_MAP, HAND_MAP])
    assert td["task_reward"].shape == (2, 1)
    td["action"] = torch.tensor([A["up"], A["down"]])
    nxt = env.step(td)["next"]
    one = env.step(TensorDict(td[:1].to_dict(), batch_size=[1]))["next"]
    assert nxt["reward"].shape == (2, 1) and torch.equal(nxt["reward"][:1], one["reward"])
    assert nxt["reward"][0] > nxt["reward"][1]  # up is towards the apple
