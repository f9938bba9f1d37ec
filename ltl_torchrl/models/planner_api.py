"""What the rest of the system asks of the planner: score demonstrations, execute formulas.

Both functions take many (formula, map) pairs at once and run them as one batch (padded over
time), stepping the Craft world with :mod:`ltl_torchrl.envs.world`.

Formulas. The planner reads *grounded* formulas (docs/spec.md §1.6: every base atom ``p``
replaced by ``(closer_p U p)``). Both functions ground their input themselves: with
``grounded=None`` (default) a formula that mentions no ``closer_*`` atom is grounded with
:func:`ltl_torchrl.ltl.ground` and one that does is taken as already grounded;
``grounded=True`` takes every formula as given, ``grounded=False`` grounds every one. Strings
are parsed.

Example:
    >>> from ltl_torchrl.envs import Map
    >>> from ltl_torchrl.models import CompositionalPlanner, rollout, score
    >>> net = CompositionalPlanner()
    >>> m = Map(agent=(3, 3), facing="down", objects={"apple": (1, 3)})
    >>> lp = score(net, ["F apple"], [m], [["up", "use"]])   # [tensor of 2 log-probs]
    >>> out = rollout(net, ["F apple"], [m], greedy=True)     # actions, traces, success, ...
"""

from __future__ import annotations

from collections.abc import Mapping, Sequence
from typing import Any

import torch
from torch import Tensor, nn

from ltl_torchrl.envs import world as W
from ltl_torchrl.envs.formula_tensors import FORMULA_KEY, tree_tensors
from ltl_torchrl.envs.maps import Map, maps_to_layout
from ltl_torchrl.envs.task import CraftTaskEnv
from ltl_torchrl.ltl import DFA, Formula, ground, parse
from ltl_torchrl.ltl.symbols import CLOSER, PROPOSITIONS
from ltl_torchrl.models.planner import (
    MEMORY_KEY,
    OBS_KEYS,
    TREE_FIELDS,
    CompositionalPlanner,
    flatten_observation,
)

__all__ = ["as_planner_net", "planner_formulas", "replay_observations", "rollout", "score",
           "teacher_forced"]

_CLOSER = frozenset(CLOSER)


def as_planner_net(planner: nn.Module) -> CompositionalPlanner:
    """The :class:`CompositionalPlanner` inside ``planner`` (itself, a trunk, an actor-critic)."""
    if isinstance(planner, CompositionalPlanner):
        return planner
    for m in planner.modules():
        if isinstance(m, CompositionalPlanner):
            return m
    raise TypeError(f"no CompositionalPlanner inside {type(planner).__name__}")


def planner_formulas(formulas: Sequence[Formula | str], grounded: bool | None = None
                     ) -> list[Formula]:
    """The grounded formulas the planner runs on (module docstring for ``grounded``)."""
    out = []
    for f in formulas:
        if isinstance(f, str):
            f = parse(f)
        if grounded is False or (grounded is None and not (f.atoms() & _CLOSER)):
            f = ground(f)
        out.append(f)
    return out


def _layout(maps: Sequence[Map | Mapping | str], device) -> tuple[Tensor, Tensor, Tensor]:
    maps = [m if isinstance(m, Map) else Map.from_json(m) for m in maps]
    return maps_to_layout(maps, device)


def _trees(net: CompositionalPlanner, formulas: list[Formula], max_nodes: int | None):
    m = max_nodes or max(f.size for f in formulas)
    td = tree_tensors(formulas, m, device=net.device)[FORMULA_KEY]
    return {k: td[k] for k in TREE_FIELDS}


def replay_observations(grid: Tensor, agent: Tensor, facing: Tensor, actions: Tensor,
                        memory: bool = False) -> Tensor:
    """The planner's observations ``[N, T, D]`` before each of the actions ``[N, T]``, replayed
    in the world from the layouts ``(grid [N, 7, 7], agent [N, 2], facing [N])``; with
    ``memory``, each followed by the memory of the cells seen so far (as ``CraftEnv``'s)."""
    world, obs = W.start(grid, agent, facing)
    seen = W.see(world.agent) if memory else None
    seq = []
    for t in range(actions.shape[1]):
        recalled = W.recall(world.grid, world.agent, seen) if memory else None
        seq.append(flatten_observation(obs.window, obs.inventory, obs.facing, recalled))
        if t + 1 < actions.shape[1]:
            world, obs = W.step(world, actions[:, t])
            seen = W.see(world.agent, seen) if memory else None
    return torch.stack(seq, 1)


def teacher_forced(net: CompositionalPlanner, obs: Tensor, tree: Mapping[str, Tensor]) -> Tensor:
    """Root embeddings ``[N, T, G]`` of the planner unrolled over observation sequences
    ``[N, T, D]`` from a zero state, each row under one formula (tree fields ``[N, ...]``);
    ``net.actor`` / ``net.critic`` read them."""
    n, t_len = obs.shape[:2]
    tree = {k: tree[k].unsqueeze(1).expand(n, t_len, *tree[k].shape[1:]) for k in TREE_FIELDS}
    return net.unroll(obs, tree, return_states=False)[0]


def score(planner: nn.Module, formulas: Sequence[Formula | str],
          maps: Sequence[Map | Mapping | str], actions: Sequence[Sequence[int | str]],
          *, grounded: bool | None = None, max_nodes: int | None = None,
          grad: bool = False) -> list[Tensor]:
    """Teacher-forced log-probabilities ``log π(a_t | formula, o_0..o_t)`` of demonstrations.

    Row ``i`` replays ``actions[i]`` from ``maps[i]`` in the world and feeds the observations
    to the planner run on (grounded) ``formulas[i]``; all rows are one batch, padded to the
    longest demonstration.

    Args:
        planner: a :class:`CompositionalPlanner` (or a module holding one).
        formulas, maps, actions: one per row; actions as indices or names of ``ACTIONS``.
        grounded: see the module docstring.
        max_nodes: node padding (default: the largest formula).
        grad: keep the autograd graph (default: no gradients).

    Returns:
        ``[tensor [len(actions[i])] for i]``, float32 log-probabilities on the planner's device.
    """
    net = as_planner_net(planner)
    if not (len(formulas) == len(maps) == len(actions)):
        raise ValueError(f"got {len(formulas)} formulas, {len(maps)} maps, {len(actions)} "
                         "action sequences; need one of each per row")
    lengths = [len(a) for a in actions]
    n, t_len = len(actions), max(lengths, default=0)
    if n == 0 or t_len == 0:
        return [torch.zeros(k, device=net.device) for k in lengths]
    dev = net.device
    padded = W.pad_actions(actions, device=dev)  # steps past a demo's end take action 0; ignored
    obs = replay_observations(*_layout(maps, dev), padded, memory=net.uses_memory)
    tree = _trees(net, planner_formulas(formulas, grounded), max_nodes)
    with torch.set_grad_enabled(grad):
        logp = torch.log_softmax(net.actor(teacher_forced(net, obs, tree)), -1)
        logp = logp.gather(-1, padded.unsqueeze(-1))[..., 0]
    return [logp[i, :k] for i, k in enumerate(lengths)]


def rollout(planner: nn.Module, formulas: Sequence[Formula | str],
            maps: Sequence[Map | Mapping | str], greedy: bool = True,
            horizon: int = W.HORIZON, *, grounded: bool | None = None,
            max_nodes: int | None = None, generator: torch.Generator | None = None
            ) -> dict[str, Any]:
    """Execute the planner on each (formula, map) pair under the task semantics (docs/spec.md §2.7).

    An episode succeeds at the first step at which the trace so far (propositions at steps
    ``0..t``, the start included) satisfies the grounded formula; it fails when progression
    proves the formula unsatisfiable, or after ``horizon`` actions. Steps and verdicts come from
    :class:`~ltl_torchrl.envs.CraftTaskEnv` (reward ``+1`` = success); an episode decided at
    step 0 (already satisfied, or already dead) takes no action.

    Args:
        greedy: take the most likely action (else sample, with ``generator`` if given; it must
            live on the planner's device).
        grounded, max_nodes: as in :func:`score`.

    Returns:
        A dict with, per row ``i``: ``actions`` (``list[list[int]]``, indices into ``ACTIONS``),
        ``traces`` (``list[list[frozenset[str]]]``: the true propositions at steps
        ``0..len(actions[i])``), ``success`` (bool tensor ``[N]``, CPU), ``log_probs``
        (``list[tensor [len(actions[i])]]``, the planner's log-probability of each action taken)
        and ``formulas`` (the grounded formulas run).
    """
    net = as_planner_net(planner)
    if len(formulas) != len(maps):
        raise ValueError(f"got {len(formulas)} formulas and {len(maps)} maps")
    dev = net.device
    forms = planner_formulas(formulas, grounded)
    n = len(forms)
    env = CraftTaskEnv(ground=False, horizon=horizon, device=dev, seed=0, memory=net.uses_memory)
    td = env.reset(maps=[m if isinstance(m, Map) else Map.from_json(m) for m in maps],
                   formulas=forms)
    # the env decides at step 1 at the earliest; step 0 is read here, from the same DFAs
    success = torch.zeros(n, dtype=torch.bool, device=dev)
    active = torch.ones(n, dtype=torch.bool, device=dev)
    for i, (f, p) in enumerate(zip(forms, td["propositions"].tolist(), strict=True)):
        dfa = DFA(f)
        state = dfa.step(dfa.initial, dfa.letter_from_vector(p))
        success[i] = dfa.accepting(state)
        active[i] = not (dfa.accepting(state) or dfa.dead(state))
    lengths = torch.zeros(n, dtype=torch.int64, device=dev)
    props, acts, logps = [td["propositions"]], [], []
    tree = _trees(net, forms, max_nodes)
    sched = net.schedule(*(tree[k] for k in TREE_FIELDS))
    hidden = out = None
    with torch.no_grad():
        for _ in range(horizon):
            if not bool(active.any()):
                break
            obs = flatten_observation(*(td[k] for k in OBS_KEYS),
                                      td[MEMORY_KEY] if net.uses_memory else None)
            emb, hidden, out = net.step(obs, sched, hidden, out)
            logp = torch.log_softmax(net.actor(emb), -1)  # [N, A]
            if greedy:
                a = logp.argmax(-1)
            else:
                a = torch.multinomial(logp.exp(), 1, generator=generator).squeeze(-1)
            td["action"] = a
            nxt = env.step(td)["next"]
            acts.append(a)
            logps.append(logp.gather(-1, a.unsqueeze(-1)).squeeze(-1))
            props.append(nxt["propositions"])
            lengths += active
            success |= active & (nxt["reward"].reshape(n) > 0)
            active &= ~nxt["done"].reshape(n)
            td = nxt
    props_all = torch.stack(props, 1).tolist()  # [N, T + 1, 12]
    acts_all = torch.stack(acts, 1) if acts else torch.zeros(n, 0, dtype=torch.int64, device=dev)
    logp_all = torch.stack(logps, 1) if logps else torch.zeros(n, 0, device=dev)
    lengths_l = lengths.tolist()
    return {
        "actions": [acts_all[i, :k].tolist() for i, k in enumerate(lengths_l)],
        "traces": [
            [frozenset(p for p, v in zip(PROPOSITIONS, row, strict=True) if v)
             for row in props_all[i][: k + 1]]
            for i, k in enumerate(lengths_l)
        ],
        "success": success.cpu(),
        "log_probs": [logp_all[i, :k] for i, k in enumerate(lengths_l)],
        "formulas": forms,
    }
