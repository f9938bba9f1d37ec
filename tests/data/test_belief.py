"""The window-limited expert: its maps agree with what was seen, its choices depend only on
what was seen, it is the oracle when everything is in view, and its episodes end by the
docs/spec.md §2.7 rule."""

import random

import pytest
import torch

from ltl_torchrl.data import belief
from ltl_torchrl.data.belief import (
    belief_actions,
    belief_rollout,
    belief_votes,
    consistent_layouts,
    frame_shifts,
    named_kinds,
    shift_cells,
)
from ltl_torchrl.data.oracle import optimal_actions
from ltl_torchrl.data.replay import replay_many
from ltl_torchrl.envs import world as W
from ltl_torchrl.envs.actions import pad_actions
from ltl_torchrl.envs.layout import sample_layout
from ltl_torchrl.envs.maps import Map, maps_to_layout
from ltl_torchrl.ltl import ACTIONS, accepts, ground, parse
from ltl_torchrl.train.planner.utils import EnvConfig, TrainingFormulas, draw_feasible_maps


def tasks(n, seed=0):
    """``n`` feasible (grounded formula, map) pairs of the planner's training sampler."""
    rng, gen = random.Random(seed), torch.Generator().manual_seed(seed)
    sampler = TrainingFormulas(EnvConfig(feasible_only=False))
    formulas, maps = [], []
    while len(formulas) < n:
        batch = [sampler(rng) for _ in range(2 * n)]
        for f, hit in zip(batch, draw_feasible_maps(batch, gen, 2, W.HORIZON), strict=True):
            if hit is not None and len(formulas) < n:
                formulas.append(ground(f))
                maps.append(hit[0])
    return formulas, maps


def test_world_window_cells_are_the_25_cells_around_the_robot_inside_the_map():
    seen = W.window_cells(torch.tensor([[3, 3], [0, 0], [6, 2]]))
    assert seen.sum(1).tolist() == [25, 9, 15]
    assert seen[1].view(7, 7)[:3, :3].all() and not seen[1].view(7, 7)[3:].any()


@pytest.mark.parametrize("seed", range(3))
def test_consistent_layouts_keep_the_seen_cells_and_place_every_named_kind(seed):
    gen = torch.Generator().manual_seed(seed)
    grid, agent, facing = sample_layout(40, gen, required=torch.ones(40, 6, dtype=torch.bool)
                                          .bernoulli_(0.5, generator=gen))
    seen = W.window_cells(agent)
    required = torch.zeros(40, 6, dtype=torch.bool)
    required[:, :2] = True  # apple and orange named (placed by the sampler only sometimes)
    out = consistent_layouts(grid, seen, required, 5, gen)
    assert out.shape == (200, 7, 7)
    flat, rows = out.flatten(1), grid.flatten(1).repeat_interleave(5, 0)
    mask = seen.repeat_interleave(5, 0)
    assert (flat[mask] == rows[mask]).all()  # every seen cell as it was
    W.start(out, agent.repeat_interleave(5, 0), facing.repeat_interleave(5, 0))  # valid maps
    present = (flat.unsqueeze(-1) == torch.arange(1, 7)).any(1)
    assert present[:, :2].all()  # named kinds always on the map
    seen_kind = ((grid.flatten(1).unsqueeze(-1) == torch.arange(1, 7)) & seen[..., None]).any(1)
    moved = present & ~seen_kind.repeat_interleave(5, 0)
    at = (flat.unsqueeze(-1) == torch.arange(1, 7)).float().argmax(1)  # [rows, 6] cell
    assert not mask.gather(1, at)[moved].any()  # re-placed kinds stand on unseen cells
    assert len({tuple(g.tolist()) for g in out[:5].flatten(1)}) > 1  # the draws differ


def test_frame_shifts_are_the_positions_the_windows_allow():
    gen = torch.Generator().manual_seed(0)
    k = 2000
    centre = frame_shifts(torch.tensor([[3, 3]] * k), torch.tensor([[3, 3]] * k), gen)
    assert {tuple(x) for x in centre.tolist()} == {(a, b) for a in (-1, 0, 1) for b in (-1, 0, 1)}
    spread = frame_shifts(torch.tensor([[2, 3]] * k), torch.tensor([[4, 3]] * k), gen)
    assert (spread[:, 0] == 0).all() and set(spread[:, 1].tolist()) == {-1, 0, 1}
    edge = frame_shifts(torch.tensor([[0, 2]] * k), torch.tensor([[3, 3]] * k), gen)
    assert (edge[:, 0] == 0).all() and set(edge[:, 1].tolist()) == {0, 1}


def test_shift_cells_moves_the_map_and_forgets_what_falls_off():
    cells = torch.arange(49).view(1, 49) % 7  # the column index
    seen = torch.ones(1, 49, dtype=torch.bool)
    moved, known = shift_cells(cells, seen, torch.tensor([[0, 1]]))
    assert (moved.view(7, 7)[:, 1:] == torch.arange(6)).all() and not known.view(7, 7)[:, 0].any()
    assert (moved.view(7, 7)[:, 0] == 0).all() and known.view(7, 7)[:, 1:].all()


@pytest.mark.parametrize("seed", range(3))
def test_every_sampled_map_shows_the_windows_the_robot_saw(seed):
    """The maps the expert draws (frame shift + re-placed unseen kinds) replay the robot's
    actions to exactly the windows it observed, at every step."""
    formulas, maps = tasks(30, seed=seed)
    grid, agent, facing = maps_to_layout(maps)
    actions = torch.randint(5, (30, 6), generator=torch.Generator().manual_seed(seed))
    world, obs = W.start(grid, agent, facing)
    windows, seen, low, high = [obs.window], W.window_cells(agent), agent.clone(), agent.clone()
    for t in range(6):
        world, obs = W.step(world, actions[:, t])
        windows.append(obs.window)
        seen |= W.window_cells(world.agent)
        low, high = torch.minimum(low, world.agent), torch.maximum(high, world.agent)
    gen = torch.Generator().manual_seed(seed)
    m = 8
    owner = torch.arange(30).repeat_interleave(m)
    shift = frame_shifts(low[owner], high[owner], gen)
    assert (shift != 0).any()  # some robots stayed in the middle rows or columns
    flat, known = shift_cells(grid.flatten(1)[owner], seen[owner], shift)
    grids = consistent_layouts(flat.view(-1, 7, 7), known, named_kinds(formulas)[owner], 1, gen)
    sample, obs = W.start(grids, agent[owner] + shift, facing[owner])
    assert torch.equal(obs.window, windows[0][owner])
    for t in range(6):
        sample, obs = W.step(sample, actions[owner, t])
        assert torch.equal(obs.window, windows[t + 1][owner])


def test_with_everything_seen_the_votes_are_the_oracles_advice():
    """A robot that started next to two edges knows where it is; with every cell seen, its
    maps are the true one and the votes are the oracle's advice."""
    formulas, maps = tasks(80)
    rim = (0, 1, 5, 6)
    edge = [i for i, m in enumerate(maps) if m.agent[0] in rim and m.agent[1] in rim]
    formulas, maps = [formulas[i] for i in edge], [maps[i] for i in edge]
    n = len(maps)
    assert n >= 10
    grid, agent, facing = maps_to_layout(maps)
    actions = torch.randint(5, (n, 2), generator=torch.Generator().manual_seed(1))
    seen = torch.ones(n, W.CELLS, dtype=torch.bool)
    votes, depth = belief_votes(formulas, grid, agent, facing, actions, seen, 4)
    padded = torch.cat([actions, torch.zeros(n, 1, dtype=torch.long)], 1)
    optimal, distance = optimal_actions(formulas, (grid, agent, facing), padded,
                                        torch.full((n,), 3))
    assert (votes == optimal[:, 2].float()).all()
    assert (depth == distance[:, 2].float()).all()


def test_knowing_the_position_removes_the_frame_shift(monkeypatch):
    """In the middle of the map the robot cannot tell (3, 3) from (2, 2): its maps put it at
    any of those; with ``position=True`` only where it is."""
    f = ground(parse("F apple"))
    m = Map(agent=(3, 3), facing="down", objects={"apple": (0, 0)})
    grid, agent, facing = maps_to_layout([m])
    none = torch.zeros(1, 0, dtype=torch.long)
    seen = W.window_cells(agent)
    shifts = []
    real = belief.frame_shifts
    monkeypatch.setattr(belief, "frame_shifts", lambda *a: shifts.append(real(*a)) or shifts[-1])
    known, _ = belief_votes([f], grid, agent, facing, none, seen, 64,
                            torch.Generator().manual_seed(0), position=True)
    assert shifts == []  # the frame is never shifted
    unknown, _ = belief_votes([f], grid, agent, facing, none, seen, 64,
                              torch.Generator().manual_seed(0))
    assert {tuple(x) for x in shifts[0].tolist()} == {(a, b) for a in (-1, 0, 1)
                                                      for b in (-1, 0, 1)}
    up, down, left, right = (ACTIONS.index(a) for a in ("up", "down", "left", "right"))
    # at (3, 3) the unseen cells form a ring around the window: every move leads towards some
    # of them; shifted frames move the ring, so the votes differ
    assert known[0, [up, down, left, right]].min() > 0
    assert not torch.equal(known, unknown)


def test_the_votes_depend_only_on_the_cells_seen():
    """Two maps that differ only where the robot has not looked get the same votes."""
    f = ground(parse("F apple"))
    a = Map(agent=(0, 0), facing="down", objects={"apple": (6, 6), "tree": (1, 1)})
    b = Map(agent=(0, 0), facing="down", objects={"apple": (0, 6), "tree": (1, 1)})
    grid, agent, facing = maps_to_layout([a, b])
    seen = W.window_cells(agent)
    out = [belief_votes([f], grid[i:i + 1], agent[i:i + 1], facing[i:i + 1],
                        torch.zeros(1, 0, dtype=torch.long), seen[i:i + 1], 16,
                        torch.Generator().manual_seed(5)) for i in range(2)]
    assert torch.equal(out[0][0], out[1][0]) and torch.equal(out[0][1], out[1][1])
    oracle = [optimal_actions([f], (grid[i:i + 1], agent[i:i + 1], facing[i:i + 1]),
                              torch.zeros(1, 1, dtype=torch.long), torch.ones(1))[0][0, 0]
              for i in range(2)]
    assert not torch.equal(oracle[0], oracle[1])  # the full-map oracle tells them apart
    down, right = ACTIONS.index("down"), ACTIONS.index("right")
    assert out[0][0][0, [down, right]].min() > 0  # both ways towards an unseen apple get votes


@pytest.mark.parametrize("memory", [True, False])
def test_rollout_episodes_end_at_first_acceptance_and_success_is_the_semantics(memory):
    formulas, maps = tasks(24, seed=3)
    actions, success = belief_rollout(formulas, maps_to_layout(maps), 4, seed=0, grounded=True,
                                      memory=memory)
    traces = replay_many(maps, [[ACTIONS[a] for a in seq] for seq in actions])
    for f, ok, trace in zip(formulas, success.tolist(), traces, strict=True):
        sets = [set(step) for step in trace]
        assert ok == accepts(f, sets)
        assert not any(accepts(f, sets[:k]) for k in range(1, len(sets)))  # stopped at the first
    early = [i for i, (seq, ok) in enumerate(zip(actions, success.tolist(), strict=True))
             if not ok and len(seq) < W.HORIZON]
    if early:  # a failure before the horizon: the formula was violated, no continuation left
        padded = pad_actions([actions[i] + [0] for i in early], W.HORIZON)
        lengths = torch.tensor([len(actions[i]) + 1 for i in early])
        _, distance = optimal_actions([formulas[i] for i in early],
                                      maps_to_layout([maps[i] for i in early]), padded, lengths)
        assert (distance[torch.arange(len(early)), lengths - 1] == 0).all()
    assert success.float().mean() > 0.7  # a competent expert (92 % / 88 % on the held-out sets)


def test_in_full_view_the_expert_follows_a_shortest_solution():
    f = ground(parse("F (apple & F tree)"))
    m = Map(agent=(3, 3), facing="down", objects={"apple": (2, 4), "tree": (5, 2)})
    actions, success = belief_rollout([f], maps_to_layout([m]), 8, grounded=True)
    optimal, distance = optimal_actions([f], maps_to_layout([m]),
                                        torch.zeros(1, 1, dtype=torch.long), torch.ones(1))
    assert success.item() and len(actions[0]) == distance[0, 0].item()


def test_labels_along_executions_mark_the_most_voted_actions():
    formulas, maps = tasks(10, seed=4)
    layout = maps_to_layout(maps)
    actions = torch.randint(5, (10, 4), generator=torch.Generator().manual_seed(2))
    lengths = torch.tensor([4, 3, 2, 1, 4, 4, 0, 2, 3, 4])
    optimal, distance = belief_actions(formulas, layout, actions, lengths, 4, seed=0)
    assert optimal.shape == (10, 4, 5) and distance.shape == (10, 4)
    t = torch.arange(4)
    assert not optimal[t >= lengths[:, None]].any() and (distance[t >= lengths[:, None]] == 0).all()
    assert (optimal.any(-1) == (distance > 0)).all()
    # step 0 is the votes of the start state: the same as asking belief_votes directly
    live = lengths > 0
    votes, _ = belief_votes([f for f, ok in zip(formulas, live, strict=True) if ok],
                            *(x[live] for x in layout), actions[live, :0],
                            W.window_cells(layout[1][live]), 4, torch.Generator().manual_seed(0))
    best = votes.max(1, keepdim=True).values
    assert torch.equal(optimal[live, 0], (votes == best) & (best > 0))
