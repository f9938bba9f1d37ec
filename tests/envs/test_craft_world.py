"""The Craft rules (docs/spec.md §2): hand-written cases per rule, map sampling, and a lockstep
check of the batched world against the pure-Python reference over thousands of random
episodes."""

import numpy as np
import pytest
import torch
from reference_world import ReferenceWorld

from ltl_torchrl.envs import CraftEnv, Map
from ltl_torchrl.envs import world as W
from ltl_torchrl.envs.actions import action_ids, pad_actions
from ltl_torchrl.envs.layout import sample_layout
from ltl_torchrl.envs.maps import layout_to_maps, maps_to_layout
from ltl_torchrl.envs.memory import recall, see
from ltl_torchrl.envs.tensordicts import world_from_tensordict
from ltl_torchrl.ltl.symbols import ACTIONS, BASE_ATOMS, FACINGS, PROPOSITIONS

A = {name: i for i, name in enumerate(ACTIONS)}
P = {name: i for i, name in enumerate(PROPOSITIONS)}


def run(m: Map, actions):
    """Worlds and observations after each action (index 0: the start) for one map."""
    world, obs = W.start(*maps_to_layout([m]))
    out = [(world, obs)]
    for a in actions:
        world, obs = W.step(world, torch.tensor([A[a]]))
        out.append((world, obs))
    return out


def props(obs) -> set[str]:
    return {p for p, v in zip(PROPOSITIONS, obs.propositions[0].tolist(), strict=True) if v}


def agent(world):
    return tuple(world.agent[0].tolist())


# ---- movement -------------------------------------------------------------------------------


def test_move_into_empty_cell_sets_facing_and_moves():
    (w0, _), (w1, _) = run(Map(agent=(3, 3), facing="down"), ["left"])
    assert agent(w1) == (3, 2) and FACINGS[int(w1.facing[0])] == "left"


@pytest.mark.parametrize("blocker", BASE_ATOMS)
def test_every_object_blocks_but_the_move_turns(blocker):
    m = Map(agent=(3, 3), facing="down", objects={blocker: (2, 3)})
    _, (w1, _) = run(m, ["up"])
    assert agent(w1) == (3, 3) and FACINGS[int(w1.facing[0])] == "up"
    assert w1.grid[0, 2, 3] == 1 + BASE_ATOMS.index(blocker)  # nothing was picked


@pytest.mark.parametrize(
    "start,action", [((0, 0), "up"), ((0, 0), "left"), ((6, 6), "down"), ((6, 6), "right")]
)
def test_moves_off_the_map_fail(start, action):
    _, (w1, _) = run(Map(agent=start, facing="down" if action != "down" else "up"), [action])
    assert agent(w1) == start and FACINGS[int(w1.facing[0])] == action


# ---- use -------------------------------------------------------------------------------------


@pytest.mark.parametrize("item", ["apple", "orange", "pear"])
def test_use_picks_the_faced_item(item):
    m = Map(agent=(3, 3), facing="right", objects={item: (3, 4)})
    (_, o0), (w1, o1) = run(m, ["use"])
    k = BASE_ATOMS.index(item)
    assert w1.grid[0, 3, 4] == 0 and w1.inventory[0, k] == 1
    assert o1.inventory[0, k] == 1.0 and item in props(o1) and item not in props(o0)
    assert agent(w1) == (3, 3)


@pytest.mark.parametrize("landmark", ["flag", "house", "tree"])
def test_use_leaves_landmarks(landmark):
    m = Map(agent=(3, 3), facing="right", objects={landmark: (3, 4)})
    _, (w1, _) = run(m, ["use"])
    assert w1.grid[0, 3, 4] == 1 + BASE_ATOMS.index(landmark)
    assert w1.inventory.sum() == 0


def test_use_on_empty_or_off_map_does_nothing():
    m = Map(agent=(0, 0), facing="up", objects={"apple": (2, 2)})
    (w0, _), (w1, _), (w2, _) = run(m, ["use", "right"])[:2] + run(
        Map(agent=(3, 3), facing="left", objects={"apple": (2, 2)}), ["use"]
    )[1:]
    assert torch.equal(w1.grid, w0.grid) and w1.inventory.sum() == 0 and agent(w1) == (0, 0)
    assert w2.inventory.sum() == 0 and w2.grid[0, 2, 2] == 1


def test_inventory_counts_several_kinds():
    m = Map(agent=(3, 3), facing="right", objects={"apple": (3, 4), "pear": (3, 2)})
    steps = run(m, ["use", "left", "use"])
    w, o = steps[-1]
    assert w.inventory[0].tolist() == [1, 0, 1]
    assert {"apple", "pear"} <= props(o)


# ---- landmark atoms ---------------------------------------------------------------------------


@pytest.mark.parametrize("cell", [(2, 2), (2, 3), (2, 4), (3, 2), (3, 4), (4, 2), (4, 3), (4, 4)])
def test_landmark_atom_in_any_of_the_8_cells(cell):
    (_, o0), = run(Map(agent=(3, 3), objects={"tree": cell}), [])
    assert "tree" in props(o0)


@pytest.mark.parametrize("cell", [(1, 3), (3, 5), (1, 1), (5, 4)])
def test_landmark_atom_false_further_away(cell):
    (_, o0), = run(Map(agent=(3, 3), objects={"house": cell}), [])
    assert "house" not in props(o0)


def test_item_on_the_grid_is_not_held():
    (_, o0), = run(Map(agent=(3, 3), objects={"apple": (3, 4)}), [])
    assert "apple" not in props(o0)


# ---- closer -----------------------------------------------------------------------------------


def test_closer_true_at_step_0_for_present_kinds_then_by_the_rules():
    m = Map(agent=(3, 3), facing="down", objects={"apple": (0, 3), "flag": (6, 6)})
    (_, o0), (_, o1) = run(m, ["left"])
    assert {p for p in props(o0) if p.startswith("closer_")} == {"closer_apple", "closer_flag"}
    assert "closer_apple" not in props(o1) and "closer_flag" not in props(o1)  # moved away


def test_closer_when_the_distance_goes_down_and_not_when_it_goes_up():
    m = Map(agent=(3, 3), facing="down", objects={"apple": (0, 3), "tree": (6, 3)})
    _, (_, o1), (_, o2), (_, o3) = run(m, ["up", "down", "left"])
    assert "closer_apple" in props(o1) and "closer_tree" not in props(o1)
    assert "closer_tree" in props(o2) and "closer_apple" not in props(o2)
    assert not ({"closer_apple", "closer_tree"} & props(o3))  # sideways: both unchanged


def test_closer_when_unchanged_and_now_facing():
    m = Map(agent=(3, 3), facing="down", objects={"apple": (2, 3), "flag": (3, 4)})
    _, (_, o1), (_, o2), (_, o3) = run(m, ["up", "up", "right"])
    assert "closer_apple" in props(o1)  # blocked, distance unchanged, now faces the apple
    assert "closer_apple" in props(o2)  # still facing it
    assert "closer_flag" in props(o3) and "closer_apple" not in props(o3)  # landmarks too


def test_closer_kept_through_an_inventory_change():
    # right: orange 3 -> 2 (closer), now facing the apple; use: orange unchanged, the
    # inventory changed and closer_orange held, so it holds; use again: nothing changed.
    m = Map(agent=(3, 3), facing="down", objects={"apple": (3, 5), "orange": (0, 4)})
    _, (_, o1), (w2, o2), (_, o3) = run(m, ["right", "use", "use"])
    assert "closer_orange" in props(o1)
    assert w2.inventory[0, 0] == 1
    assert "closer_orange" in props(o2)
    assert "closer_apple" in props(o2)  # 1 -> 0: the held item is at distance 0
    assert not ({"closer_orange", "closer_apple"} & props(o3))


def test_inventory_change_alone_does_not_make_closer():
    m = Map(agent=(3, 3), facing="right",
            objects={"apple": (3, 4), "flag": (2, 3), "orange": (6, 0)})
    *_, (_, o2), (_, o3) = run(m, ["up", "right", "use"])  # blocked, blocked, pick the apple
    assert "closer_orange" not in props(o2) and "apple" in props(o3)
    assert "closer_orange" not in props(o3)  # closer_orange was false at t-1


def test_absent_kind_is_never_closer_and_at_absent_distance():
    steps = run(Map(agent=(3, 3), facing="down"), ["up", "left", "use", "down"])
    for w, o in steps:
        assert (w.distance == W.ABSENT_DISTANCE).all()
        assert not any(p.startswith("closer_") for p in props(o))


# ---- map sampling -------------------------------------------------------------------------------


def _placement_order_exists(grid: np.ndarray) -> bool:
    """Some order of placing the objects obeys "at most 2 occupied 4-neighbours" (remove, in
    reverse, any object that satisfies it among the remaining ones)."""
    left = {(r, c) for r, c in zip(*np.nonzero(grid), strict=True)}
    while left:
        for r, c in sorted(left):
            crowd = sum((r + dr, c + dc) in left for dr, dc in W.MOVES.values())
            if crowd <= W.MAX_OCCUPIED_NEIGHBOURS:
                left.remove((r, c))
                break
        else:
            return False
    return True


def test_sampling_rules():
    n = 4000
    g = torch.Generator().manual_seed(0)
    required = torch.rand(n, W.N_OBJECTS, generator=g) < 0.5
    grid, agent_, facing = sample_layout(n, g, required)
    flat = grid.view(n, -1)
    present = torch.stack([(flat == k + 1).sum(1) for k in range(W.N_OBJECTS)], 1)
    assert present.max() <= 1  # at most one of each kind
    assert (present[required] == 1).all()  # the required ones always
    optional = present[~required].float().mean().item()
    assert abs(optional - W.PLACE_PROB) < 0.03
    assert (grid[torch.arange(n), agent_[:, 0], agent_[:, 1]] == 0).all()  # start cell empty
    assert set(facing.tolist()) == set(range(4))
    assert all(_placement_order_exists(g_) for g_ in grid[:500].numpy())
    # every cell can host the agent; placement reaches every cell
    assert len({tuple(a) for a in agent_.tolist()}) == W.CELLS
    assert (flat > 0).any(0).all()


def test_dense_maps_still_obey_the_neighbour_rule():
    g = torch.Generator().manual_seed(1)
    grid, _, _ = sample_layout(2000, g, torch.ones(2000, 6, dtype=torch.bool))
    assert ((grid.view(2000, -1) > 0).sum(1) == 6).all()
    assert all(_placement_order_exists(g_) for g_ in grid.numpy())


def test_neighbour_counts_and_window_cells_by_brute_force():
    g = torch.Generator().manual_seed(3)
    grid, agent, _ = sample_layout(50, g, torch.ones(50, 6, dtype=torch.bool))
    occupied = grid.view(50, -1) > 0
    counts, window = W.neighbour_counts(occupied.long()), W.window_cells(agent)
    for i in range(50):
        for r in range(7):
            for c in range(7):
                near = [(r + dr, c + dc) for dr, dc in ((1, 0), (-1, 0), (0, 1), (0, -1))]
                expect = sum(bool(grid[i, a, b]) for a, b in near if 0 <= a < 7 and 0 <= b < 7)
                assert counts[i, r * 7 + c] == expect
                inside = abs(r - agent[i, 0]) <= 2 and abs(c - agent[i, 1]) <= 2
                assert window[i, r * 7 + c] == inside


def test_sampling_is_a_function_of_the_generator():
    a = sample_layout(64, torch.Generator().manual_seed(5))
    b = sample_layout(64, torch.Generator().manual_seed(5))
    c = sample_layout(64, torch.Generator().manual_seed(6))
    assert all(torch.equal(x, y) for x, y in zip(a, b, strict=True))
    assert not torch.equal(a[0], c[0])


def test_start_rejects_invalid_layouts():
    grid = torch.zeros(1, 7, 7, dtype=torch.int64)
    grid[0, 0, 0] = grid[0, 1, 1] = 1
    with pytest.raises(ValueError, match="at most one"):
        W.start(grid, torch.tensor([[3, 3]]), torch.tensor([0]))
    grid[0, 1, 1] = 7
    with pytest.raises(ValueError, match="ids"):
        W.start(grid, torch.tensor([[3, 3]]), torch.tensor([0]))
    grid[0, 1, 1] = 0
    with pytest.raises(ValueError, match="empty cell"):
        W.start(grid, torch.tensor([[0, 0]]), torch.tensor([0]))


# ---- lockstep with the reference ----------------------------------------------------------------


def _check_lockstep(n: int, steps: int, place_prob: float, seed: int, through_env: bool):
    g = torch.Generator().manual_seed(seed)
    layout = sample_layout(n, g, place_prob=place_prob)
    maps = layout_to_maps(*layout)
    refs = [ReferenceWorld(m.objects, m.agent, m.facing) for m in maps]
    keys = ("window", "inventory", "facing", "propositions", "memory")
    if through_env:
        env = CraftEnv(horizon=10**6, memory=True)
        td = env.reset(maps=maps)
        obs = {k: td[k] for k in keys}
        world = world_from_tensordict(td)
    else:
        world, o = W.start(*layout)
        seen = see(world.agent)
        obs = {**o._asdict(), "memory": recall(world.grid, world.agent, seen)}
    # actions biased towards `use` so that many items get picked
    probs = torch.tensor([0.19, 0.19, 0.19, 0.19, 0.24])
    for t in range(steps + 1):
        window = obs["window"]  # one-hot over channels: check that, then the channel ids
        assert (window.sum(1) == 1).all()
        assert window.argmax(1).tolist() == [r.window() for r in refs]
        assert obs["propositions"].tolist() == [r.propositions() for r in refs], t
        inv = [[r.inventory[x] for x in ("apple", "orange", "pear")] for r in refs]
        assert obs["inventory"].tolist() == inv
        assert obs["facing"].argmax(1).tolist() == [FACINGS.index(r.facing) for r in refs]
        assert world.agent.tolist() == [list(r.agent) for r in refs]
        assert world.grid.tolist() == [r.grid() for r in refs]
        assert world.steps.tolist() == [t] * n
        memory = obs["memory"]  # the window's one-hot where seen, zeros elsewhere
        assert (memory.sum(1) <= 1).all()
        channel = torch.where(memory.sum(1) > 0, memory.argmax(1), -1)
        assert channel.tolist() == [r.memory() for r in refs], t
        if t == steps:
            break
        action = torch.multinomial(probs, n, replacement=True, generator=g)
        for r, a in zip(refs, action.tolist(), strict=True):
            r.step(a)
        if through_env:
            td["action"] = action
            td = env.step(td)["next"]
            obs = {k: td[k] for k in keys}
            world = world_from_tensordict(td)
        else:
            world, o = W.step(world, action)
            seen = see(world.agent, seen)
            obs = {**o._asdict(), "memory": recall(world.grid, world.agent, seen)}
    return sum(sum(r.inventory.values()) for r in refs)


def test_lockstep_with_reference_world_functions():
    picked = _check_lockstep(n=2000, steps=30, place_prob=0.9, seed=0, through_env=False)
    assert picked > 600  # the rules of `use` were exercised


def test_lockstep_with_reference_through_the_env():
    _check_lockstep(n=1500, steps=20, place_prob=W.PLACE_PROB, seed=1, through_env=True)


def test_pad_actions_takes_names_or_indices_and_refuses_unknown_ones():
    padded = pad_actions([["up", "use"], [4], torch.tensor([0, 1, 2])], length=4)
    assert padded.tolist() == [[1, 4, 0, 0], [4, 0, 0, 0], [0, 1, 2, 0]]
    assert pad_actions([["left"], []]).shape == (2, 1)
    for bad in (["jump"], [5], [-1]):
        with pytest.raises(ValueError, match="unknown action"):
            action_ids(bad)
