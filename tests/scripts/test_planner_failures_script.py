"""``scripts/planner_failures.py``: what the window hides, and the first-step bound (1 when the
goal is in view, below 1 when a grounded ``G p`` must guess where ``p`` is)."""

import torch
from _scripts import load_script

from ltl_torchrl.envs.maps import Map, maps_to_layout
from ltl_torchrl.ltl import ground, parse
from ltl_torchrl.ltl.symbols import BASE_ATOMS


def bound(script, text, m, samples=40):
    f = ground(parse(text))
    grid, agent, facing = maps_to_layout([m])
    named = torch.tensor([[a in f.atoms() for a in BASE_ATOMS]])
    return script.first_step_bound(f, grid[0], agent[0], facing[0], named, samples,
                                   torch.Generator().manual_seed(0))


def test_hidden_means_a_named_object_outside_the_window():
    script = load_script("planner_failures")
    maps = [Map(agent=(3, 3), objects={"apple": (1, 1), "tree": (6, 6)}),
            Map(agent=(0, 0), objects={"apple": (2, 2), "tree": (6, 6)})]
    grid, agent, _ = maps_to_layout(maps)
    apple = torch.tensor([[a == "apple" for a in BASE_ATOMS]] * 2)
    tree = torch.tensor([[a == "tree" for a in BASE_ATOMS]] * 2)
    assert script.hidden(grid, agent, apple).tolist() == [False, False]
    assert script.hidden(grid, agent, tree).tolist() == [True, True]
    in_view, out_of_view = script.views(grid, agent)
    apple_i, tree_i = BASE_ATOMS.index("apple"), BASE_ATOMS.index("tree")
    assert in_view[:, apple_i].tolist() == [True, True]
    assert out_of_view[:, tree_i].tolist() == [True, True]
    assert not (in_view & out_of_view).any()
    assert not in_view[:, BASE_ATOMS.index("flag")].any()  # not on the map: neither
    assert not out_of_view[:, BASE_ATOMS.index("flag")].any()


def test_first_step_bound_is_one_in_view_and_below_one_for_a_guess():
    script = load_script("planner_failures")
    in_view = Map(agent=(3, 3), facing="down", objects={"apple": (1, 3)})
    assert bound(script, "F apple", in_view) == 1.0
    # G apple: every step must get closer to the apple; from the corner with the apple out of
    # view, down and right are both possible first moves, and each is wrong on some maps
    guess = Map(agent=(0, 0), facing="up", objects={"apple": (4, 4)})
    b = bound(script, "G apple", guess)
    assert 0.2 < b < 1.0, b
