"""CraftEnv: specs, seeding, resets (partial, from maps, from a state), Map JSON, replay."""

import json

import numpy as np
import pytest
import torch
from reference_world import ReferenceWorld
from tensordict import TensorDict
from torchrl.envs.utils import check_env_specs

from ltl_torchrl.envs import CraftEnv, Map
from ltl_torchrl.envs import world as W
from ltl_torchrl.envs.layout import sample_layout
from ltl_torchrl.envs.maps import layout_to_maps, maps_to_layout
from ltl_torchrl.envs.memory import see
from ltl_torchrl.ltl.symbols import ACTIONS


@pytest.mark.parametrize(
    "kwargs",
    [{}, {"batch_size": [4]}, {"batch_size": [2, 3]}, {"batch_size": [3], "one_hot_actions": True},
     {"batch_size": [2, 3], "memory": True}],
)
def test_check_env_specs(kwargs):
    check_env_specs(CraftEnv(seed=0, **kwargs))


def test_keys_shapes_and_dtypes():
    env = CraftEnv(batch_size=[5], seed=0)
    td = env.reset()
    assert td["window"].shape == (5, 8, 5, 5) and td["window"].dtype == torch.float32
    assert td["inventory"].shape == (5, 3) and td["inventory"].dtype == torch.float32
    assert td["facing"].shape == (5, 4) and (td["facing"].sum(-1) == 1).all()
    assert td["propositions"].shape == (5, 12) and td["propositions"].dtype == torch.bool
    assert td["world", "grid"].shape == (5, 7, 7) and td["world", "grid"].dtype == torch.int64
    assert td["world", "agent"].shape == (5, 2) and td["world", "facing"].shape == (5,)
    assert env.action_spec.shape == (5,) and env.action_spec.space.n == len(ACTIONS)


def test_plain_env_truncates_at_the_horizon_with_zero_reward():
    env = CraftEnv(batch_size=[3], seed=0)
    data = env.rollout(25, break_when_any_done=False)
    assert (data["next", "reward"] == 0).all()
    done = data["next", "done"].squeeze(-1)
    assert done[:, 19].all() and not done[:, :19].any() and not done[:, 20:].any()
    assert (data["next", "truncated"] == data["next", "done"]).all()
    assert not data["next", "terminated"].any()
    assert (data["world", "steps"][:, 20] == 0).all()  # auto-reset started a new episode


def test_custom_horizon():
    data = CraftEnv(batch_size=[2], horizon=5, seed=0).rollout(5)
    assert data.shape == (2, 5) and data["next", "truncated"][:, -1].all()


def test_seeding_reproduces_maps_and_rollouts():
    def roll(seed):
        env = CraftEnv(batch_size=[6], seed=seed)
        torch.manual_seed(123)  # the random policy draws from the global generator
        return env.rollout(30, break_when_any_done=False)

    a, b, c = roll(7), roll(7), roll(8)
    assert torch.equal(a["world", "grid"], b["world", "grid"])
    assert torch.equal(a["next", "propositions"], b["next", "propositions"])
    assert not torch.equal(a["world", "grid"], c["world", "grid"])
    env = CraftEnv(batch_size=[6])
    env.set_seed(7)
    assert torch.equal(env.reset()["world", "grid"], a["world", "grid"][:, 0])


def test_partial_reset_leaves_other_rows_untouched():
    env = CraftEnv(batch_size=[6], seed=0)
    td = env.reset()
    for _ in range(3):
        td["action"] = env.action_spec.rand()
        td = env.step(td)["next"]
    before = td.clone()
    mask = torch.tensor([True, False, True, False, False, True]).unsqueeze(-1)
    td["_reset"] = mask
    out = env.reset(td, set_state=False)  # fresh maps (set_state=True: restart these layouts)
    keep = ~mask.squeeze(-1)
    keys = ("window", "propositions", ("world", "grid"), ("world", "agent"), ("world", "steps"))
    for key in keys:
        assert torch.equal(out[key][keep], before[key][keep]), key
    assert (out["world", "steps"][mask.squeeze(-1)] == 0).all()
    assert (before["world", "steps"] == 3).all()
    assert not torch.equal(out["world", "grid"][~keep], before["world", "grid"][~keep])
    # set_state=True restarts the reset rows from their own current layout
    before["_reset"] = mask
    again = env.reset(before.clone(), set_state=True)
    assert torch.equal(again["world", "grid"], before["world", "grid"])
    present = again["world", "distance"][~keep] < W.ABSENT_DISTANCE
    assert (again["world", "steps"][~keep] == 0).all()
    assert torch.equal(again["world", "closer"][~keep], present)  # step 0: present kinds


def test_partial_reset_returns_the_full_batch_from_private_reset():
    env = CraftEnv(batch_size=[4], seed=0)
    td = env.reset()
    td["_reset"] = torch.tensor([[False], [True], [False], [False]])
    out = env._reset(td)
    assert out.batch_size == (4,)
    assert torch.equal(out["world", "grid"][0], td["world", "grid"][0])


def test_auto_reset_resets_only_done_rows():
    env = CraftEnv(batch_size=[4], horizon=3, seed=0)
    td = env.reset()
    td["world", "steps"][:2] = 1  # rows 0, 1 hit the horizon one step earlier
    td["action"] = torch.zeros(4, dtype=torch.int64)
    td, nxt = env.step_and_maybe_reset(td)
    td, nxt = env.step_and_maybe_reset(nxt.set("action", torch.zeros(4, dtype=torch.int64)))
    assert td["next", "done"].squeeze(-1).tolist() == [True, True, False, False]
    assert nxt["world", "steps"].tolist() == [0, 0, 2, 2]
    assert torch.equal(nxt["world", "grid"][2:], td["next", "world", "grid"][2:])


def test_reset_with_required_objects():
    env = CraftEnv(batch_size=[200], place_prob=0.0, seed=0)
    required = CraftEnv.required_mask([["apple", "tree"]] * 200)
    grid = env.reset(required=required)["world", "grid"].view(200, -1)
    apple, tree = 1, 6
    assert ((grid == apple).sum(1) == 1).all() and ((grid == tree).sum(1) == 1).all()
    assert ((grid > 0).sum(1) == 2).all()  # nothing else at place_prob 0


def test_reset_from_maps_and_set_state():
    maps = [
        Map(agent=(3, 3), facing="up", objects={"apple": (1, 3), "flag": (5, 5)}),
        Map(agent=(0, 6), facing="left", objects={"tree": (0, 5)}),
    ]
    env = CraftEnv()
    td = env.reset(maps=maps)
    assert td.batch_size == (2,) and CraftEnv.maps(td) == maps
    assert td["propositions"][1, 5].item()  # the tree is next to the robot
    # set_state starts from the world entries of a tensordict
    other = CraftEnv(batch_size=[2], seed=3).reset()
    again = CraftEnv(batch_size=[2]).reset(other.select("world").clone(), set_state=True)
    assert CraftEnv.maps(again) == CraftEnv.maps(other)
    assert torch.equal(again["window"], other["window"])


def test_partial_reset_to_maps():
    env = CraftEnv(batch_size=[3], seed=0)
    td = env.reset()
    m = Map(agent=(6, 6), facing="down", objects={"pear": (0, 0)})
    td["_reset"] = torch.tensor([[False], [True], [False]])
    before = td.clone()
    out = env.reset(td, set_state=False, maps=[m])  # one map per reset row (or one per row)
    assert CraftEnv.maps(out)[1] == m
    assert torch.equal(out["world", "grid"][[0, 2]], before["world", "grid"][[0, 2]])


def test_replay_of_a_demonstration_is_a_short_step_loop():
    m = Map(agent=(3, 3), facing="down", objects={"apple": (1, 3), "flag": (5, 4)})
    actions = ["up", "use", "down", "down", "right"]
    env = CraftEnv()
    td = env.reset(maps=[m])
    ref = ReferenceWorld(m.objects, m.agent, m.facing)
    trace = [td["propositions"][0].tolist()]
    for a in actions:
        td["action"] = torch.tensor([ACTIONS.index(a)])
        td = env.step(td)["next"]
        ref.step(ACTIONS.index(a))
        trace.append(td["propositions"][0].tolist())
        assert trace[-1] == ref.propositions()
    assert trace[2][0] and trace[-1][3]  # apple held after `use`; flag adjacent at the end


def test_step_is_a_pure_function_of_the_tensordict():
    env = CraftEnv(batch_size=[8], seed=0)
    td = env.reset()
    td["action"] = env.action_spec.rand()
    a = env.step(td.clone())["next"]
    b = env.step(td.clone())["next"]
    assert (a == b).all()


def test_any_batch_shape_on_an_unbatched_env():
    env = CraftEnv(seed=0)
    td = env.reset(TensorDict(batch_size=[2, 3]))
    td["action"] = torch.randint(0, 5, (2, 3))
    out = env.step(td)["next"]
    assert out["window"].shape == (2, 3, 8, 5, 5) and out["world", "grid"].shape == (2, 3, 7, 7)


def test_one_hot_actions_are_cast():
    env = CraftEnv(batch_size=[2], one_hot_actions=True)
    td = env.reset(maps=[Map(agent=(3, 3), facing="down")] * 2)
    td["action"] = torch.nn.functional.one_hot(torch.tensor([1, 2]), 5).bool()
    out = env.step(td)["next"]
    assert out["world", "agent"].tolist() == [[2, 3], [3, 2]]


# ---- Map -----------------------------------------------------------------------------------------


def test_map_json_round_trip():
    m = Map(agent=(2, 5), facing="right", objects={"tree": (0, 0), "apple": (6, 6)})
    data = m.to_json()
    assert data == {"size": 7, "agent": [2, 5], "facing": "right",
                    "objects": {"apple": [6, 6], "tree": [0, 0]}}
    assert Map.from_json(json.dumps(data)) == m and Map.from_json(data) == m
    assert hash(Map.from_json(data)) == hash(m)


def test_maps_and_tensors_round_trip():
    layout = sample_layout(300, torch.Generator().manual_seed(0))
    maps = layout_to_maps(*layout)
    assert all(Map.from_json(json.loads(json.dumps(m.to_json()))) == m for m in maps)
    again = maps_to_layout(maps)
    assert all(torch.equal(x, y) for x, y in zip(layout, again, strict=True))


@pytest.mark.parametrize(
    "kwargs",
    [
        {"agent": (7, 0)},
        {"agent": (0, 0), "facing": "north"},
        {"agent": (0, 0), "objects": {"banana": (1, 1)}},
        {"agent": (0, 0), "objects": {"apple": (0, 0)}},
        {"agent": (0, 0), "objects": {"apple": (1, 1), "pear": (1, 1)}},
        {"agent": (0, 0), "size": 9},
        # coordinates are integers, never truncated or coerced
        {"agent": (2.9, 3.9)},
        {"agent": (True, 1)},
        {"agent": ("2", "3")},
        {"agent": "23"},
        {"agent": (1, 2, 3)},
        {"agent": (0, 0), "objects": {"apple": (1.0, 1)}},
        {"agent": (0, 0), "objects": [("apple", (1, 1))]},
    ],
)
def test_invalid_maps_raise(kwargs):
    with pytest.raises(ValueError):
        Map(**kwargs)


def test_map_cells_take_numpy_and_torch_integers():
    m = Map(agent=(np.int64(2), torch.tensor(3)), objects={"apple": [np.int8(1), 3]})
    assert m.agent == (2, 3) and m.objects == {"apple": (1, 3)}
    assert all(type(v) is int for v in (*m.agent, *m.objects["apple"]))


@pytest.mark.parametrize("data, words", [
    ({"agent": [1, 1]}, "no 'facing'"),
    ({"facing": "up", "objects": {}}, "no 'agent'"),
    ([1, 1], "JSON object"),
    ({"agent": [1.5, 1], "facing": "up"}, "pair of integers"),
])
def test_invalid_map_json_raises_value_error(data, words):
    with pytest.raises(ValueError, match=words):
        Map.from_json(data)
    assert Map.from_json({"agent": [1, 1], "facing": "up"}).objects == {}  # objects: optional


def test_collector_with_auto_resets():
    from torchrl.collectors import Collector

    env = CraftEnv(batch_size=[4], seed=0)
    collector = Collector(env, None, frames_per_batch=4 * 45, total_frames=4 * 45)
    data = next(iter(collector))
    collector.shutdown()
    assert data.batch_size == (4, 45)
    steps = data["world", "steps"]
    assert (steps[:, 20] == 0).all() and (steps[:, 40] == 0).all()  # restarted at the horizon
    assert (data["next", "world", "steps"] == steps + 1).all()


def test_memory_is_kept_across_steps_and_cleared_by_resets_of_its_row():
    """``memory=True``: the cells seen only grow within an episode (a collector carries them
    through ``step_mdp``), the window is the memory's centre, and a reset row starts again from
    its first window while the other rows keep theirs."""
    from torchrl.collectors import Collector

    env = CraftEnv(batch_size=[4], horizon=6, seed=0, memory=True)
    collector = Collector(env, None, frames_per_batch=4 * 10, total_frames=4 * 10)
    data = next(iter(collector))
    collector.shutdown()
    seen = data["seen"].sum((-1, -2))  # [4, 10]
    fresh = data["world", "steps"] == 0
    assert (seen[fresh] == 25).all()  # one window after a reset
    grows = seen[:, 1:] >= seen[:, :-1]
    assert grows[~fresh[:, 1:]].all() and (seen[:, 5] > 25).any()
    assert torch.equal(data["memory"][..., 4:9, 4:9], data["window"])
    assert ((data["memory"].sum(2) > 0).sum((-1, -2)) == seen).all()  # one channel per seen cell
    td = env.reset()
    for _ in range(4):
        td["action"] = torch.tensor([0, 2, 1, 3])
        td = env.step(td)["next"]
    td["_reset"] = torch.tensor([[True], [False], [False], [False]])
    out = env.reset(td, set_state=False)
    assert torch.equal(out["seen"][1:], td["seen"][1:])
    assert torch.equal(out["seen"][0], see(out["world", "agent"][:1])[0])
