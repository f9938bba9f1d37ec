"""What the rest of the system asks of the planner: score demonstrations, execute formulas.

Both functions take many (formula, map) pairs at once and run them as one batch: ``score``
replays demonstrations in the Craft world (:mod:`ltl_torchrl.envs.world`, padded over time),
``rollout`` executes the planner in :class:`~ltl_torchrl.envs.CraftTaskEnv` through TorchRL's
``env.rollout``.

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
from tensordict import TensorDictBase
from tensordict.nn import TensorDictModuleBase
from torch import Tensor, nn
from torchrl.envs import Transform, TransformedEnv

from ltl_torchrl.envs import world as W
from ltl_torchrl.envs.actions import pad_actions
from ltl_torchrl.envs.formula_tensors import FORMULA_KEY, tree_tensors
from ltl_torchrl.envs.maps import Map, maps_to_layout
from ltl_torchrl.envs.memory import recall, see
from ltl_torchrl.envs.task import CraftTaskEnv
from ltl_torchrl.ltl import Formula, ground, parse
from ltl_torchrl.ltl.symbols import CLOSER, PROPOSITIONS
from ltl_torchrl.models.planner import CompositionalPlanner
from ltl_torchrl.models.planner_arch import MEMORY_KEY, OBS_KEYS, TREE_FIELDS, flatten_observation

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
    seen = see(world.agent) if memory else None
    seq = []
    for t in range(actions.shape[1]):
        recalled = recall(world.grid, world.agent, seen) if memory else None
        seq.append(flatten_observation(obs.window, obs.inventory, obs.facing, recalled))
        if t + 1 < actions.shape[1]:
            world, obs = W.step(world, actions[:, t])
            seen = see(world.agent, seen) if memory else None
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
    padded = pad_actions(actions, device=dev)  # steps past a demo's end take action 0; ignored
    obs = replay_observations(*_layout(maps, dev), padded, memory=net.uses_memory)
    tree = _trees(net, planner_formulas(formulas, grounded), max_nodes)
    with torch.set_grad_enabled(grad):
        logp = torch.log_softmax(net.actor(teacher_forced(net, obs, tree)), -1)
        logp = logp.gather(-1, padded.unsqueeze(-1))[..., 0]
    return [logp[i, :k] for i, k in enumerate(lengths)]


class _EpisodePolicy(TensorDictModuleBase):
    """The planner's policy over the ``N`` rows of one :func:`rollout`, for ``env.rollout``.

    The tree schedule is built once (a rollout's formulas do not change) and the recurrent
    state ``[N, M, G + S]`` is kept here, not stored by the rollout at every step. All ``N``
    rows are stepped at every call: those finished (zeroed by partial steps) or left out
    (``rows``: the rows the rollout runs) change nothing for the others, and every number and
    sample is that of the whole batch, whichever rows still run.
    """

    def __init__(self, net: CompositionalPlanner, tree: Mapping[str, Tensor], greedy: bool,
                 generator: torch.Generator | None, rows: Tensor | None = None):
        super().__init__()
        self.net = net
        self.sched = net.schedule(*(tree[k] for k in TREE_FIELDS))
        self.greedy = greedy
        self.generator = generator
        self.rows = rows
        self.hidden = self.out = None
        self.in_keys = [*OBS_KEYS, *([MEMORY_KEY] if net.uses_memory else [])]
        self.out_keys = ["action", "action_log_prob"]

    def forward(self, td: TensorDictBase) -> TensorDictBase:
        obs = flatten_observation(*(td.get(k) for k in self.in_keys))
        if self.rows is not None:
            obs = obs.new_zeros(self.sched.shape[0], obs.shape[-1]).index_copy_(0, self.rows, obs)
        emb, self.hidden, self.out = self.net.step(obs, self.sched, self.hidden, self.out)
        logp = torch.log_softmax(self.net.actor(emb), -1)  # [N, A]
        if self.greedy:
            a = logp.argmax(-1)
        else:
            a = torch.multinomial(logp.exp(), 1, generator=self.generator).squeeze(-1)
        logp = logp.gather(-1, a.unsqueeze(-1)).squeeze(-1)
        if self.rows is not None:
            a, logp = a[self.rows], logp[self.rows]
        td.set("action", a)
        td.set("action_log_prob", logp)
        return td


class _Records(Transform):
    """Keeps in a rollout's records only what :func:`rollout` reads: the env's observations
    (the memory among them) would otherwise be copied and stacked at every step."""

    KEYS = ("action", "action_log_prob", ("next", "propositions"), ("next", "reward"),
            ("next", "world", "steps"))

    def _post_step_mdp_hooks(self, tensordict: TensorDictBase, tensordict_: TensorDictBase
                             ) -> tuple[TensorDictBase, TensorDictBase]:
        return tensordict.select(*self.KEYS), tensordict_


def rollout(planner: nn.Module, formulas: Sequence[Formula | str],
            maps: Sequence[Map | Mapping | str], greedy: bool = True,
            horizon: int = W.HORIZON, *, grounded: bool | None = None,
            max_nodes: int | None = None, generator: torch.Generator | None = None
            ) -> dict[str, Any]:
    """Execute the planner on each (formula, map) pair under the task semantics (docs/spec.md §2.7).

    An episode succeeds at the first step at which the trace so far (propositions at steps
    ``0..t``, the start included) satisfies the grounded formula; it fails when progression
    proves the formula unsatisfiable, or after ``horizon`` actions. Steps and verdicts come from
    :class:`~ltl_torchrl.envs.CraftTaskEnv` (reward ``+1`` = success), driven by its
    ``rollout`` (partial steps: a finished episode is not stepped again, the rollout stops when
    all are); an episode decided at step 0 (already satisfied, or already dead: the env's
    verdict on its reset) takes no action and is left out of the rollout.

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
    maps = [m if isinstance(m, Map) else Map.from_json(m) for m in maps]
    n = len(forms)
    env = TransformedEnv(CraftTaskEnv(ground=False, horizon=horizon, device=dev, seed=0,
                                      memory=net.uses_memory), _Records())
    start = env.reset(maps=maps, formulas=forms)
    state = start["dfa_state"]
    table = env.base_env.table
    success = table.accepting[state].clone()
    active = ~(success | table.dead[state])
    lengths = torch.zeros(n, dtype=torch.int64, device=dev)
    acts = torch.zeros(n, 0, dtype=torch.int64, device=dev)
    logps = torch.zeros(n, 0, device=dev)
    props = start["propositions"].unsqueeze(1)  # [N, T + 1, 12]
    if bool(active.any()):
        rows = active.nonzero().squeeze(-1)
        policy = _EpisodePolicy(net, _trees(net, forms, max_nodes), greedy, generator,
                                None if bool(active.all()) else rows)
        with torch.no_grad():
            steps = env.rollout(horizon, policy, auto_reset=False, tensordict=start[rows],
                                break_when_any_done=False, break_when_all_done=True)
        t_len = steps.shape[1]
        acts, logps = acts.new_zeros(n, t_len), logps.new_zeros(n, t_len)
        acts[rows], logps[rows] = steps["action"], steps["action_log_prob"]
        props = props.repeat(1, t_len + 1, 1)
        props[rows, 1:] = steps["next", "propositions"]
        last = steps[:, -1]  # a finished row's records repeat its last step
        lengths[rows] = last["next", "world", "steps"]
        success[rows] = last["next", "reward"][:, 0] > 0
    props_all = props.tolist()  # [N, T + 1, 12]
    lengths_l = lengths.tolist()
    return {
        "actions": [acts[i, :k].tolist() for i, k in enumerate(lengths_l)],
        "traces": [
            [frozenset(p for p, v in zip(PROPOSITIONS, row, strict=True) if v)
             for row in props_all[i][: k + 1]]
            for i, k in enumerate(lengths_l)
        ],
        "success": success.cpu(),
        "log_probs": [logps[i, :k] for i, k in enumerate(lengths_l)],
        "formulas": forms,
    }
