"""The planner as TorchRL modules (``models.planner``'s network inside): a recurrent
TensorDict trunk with its primer, and the actor-critic that collectors and losses use.

TensorDict keys (see also ``docs/design.md``):

- read: ``window [*, 8, 5, 5]``, ``inventory [*, 3]``, ``facing [*, 4]`` (and ``memory
  [*, 8, 13, 13]`` when ``memory_hidden > 0``), the ``("formula", ...)``
  entries, ``is_init [*, 1]``, and the recurrent state ``planner_hidden [*, M, G]`` and
  ``planner_out [*, M, S]`` (zeros where ``is_init``; absent means zeros);
- written: ``planner_embedding [*, G]``, ``("next", "planner_hidden")`` and
  ``("next", "planner_out")``; the heads add ``logits [*, 5]``, ``action``, ``action_log_prob``
  and ``state_value [*, 1]``.

Example:
    >>> net = CompositionalPlanner()
    >>> actor_critic = make_planner_actor_critic(net, max_nodes=32)
    >>> primer = actor_critic.make_tensordict_primer()              # append to the task env
    >>> policy = actor_critic.get_policy_operator()                 # for collectors
    >>> critic = actor_critic.get_value_operator()                  # for A2CLoss / GAE
"""

from __future__ import annotations

from tensordict import TensorDictBase
from tensordict.nn import TensorDictModule, TensorDictModuleBase, TensorDictSequential
from torch.distributions import Categorical
from torchrl.data import Unbounded
from torchrl.modules import (
    ActorValueOperator,
    OneHotCategorical,
    ProbabilisticActor,
    ValueOperator,
    recurrent_mode,
)

from ltl_torchrl.envs.formula_tensors import FORMULA_KEY
from ltl_torchrl.models.planner import CompositionalPlanner
from ltl_torchrl.models.planner_arch import (
    EMBED_KEY,
    HIDDEN_KEY,
    MEMORY_KEY,
    OBS_KEYS,
    OUT_KEY,
    TREE_FIELDS,
    flatten_observation,
)

__all__ = ["PlannerActorCritic", "PlannerTrunk", "make_planner_actor_critic"]


class PlannerTrunk(TensorDictModuleBase):
    """The planner as a TensorDict module: observation, trees and state in; embedding and
    next state out (keys in the module docstring). Heads are separate modules
    (:func:`make_planner_actor_critic`).

    Args:
        net: the :class:`CompositionalPlanner`.
        max_nodes: ``M``, the node padding of the env's ``"formula"`` entries (for the primer).
        default_recurrent_mode: mode when no :class:`~torchrl.modules.set_recurrent_mode` is
            active (``False``: one step per call).
    """

    def __init__(self, net: CompositionalPlanner, max_nodes: int,
                 default_recurrent_mode: bool = False):
        super().__init__()
        self.net = net
        self.max_nodes = max_nodes
        self._recurrent_mode = default_recurrent_mode
        memory = [MEMORY_KEY] if net.uses_memory else []
        self.in_keys = [*OBS_KEYS, *memory, *((FORMULA_KEY, f) for f in TREE_FIELDS),
                        HIDDEN_KEY, OUT_KEY, "is_init"]
        self.out_keys = [EMBED_KEY, ("next", HIDDEN_KEY), ("next", OUT_KEY)]

    @property
    def recurrent_mode(self) -> bool:
        rm = recurrent_mode()
        return bool(self._recurrent_mode) if rm is None else rm

    def make_tensordict_primer(self):
        """A :class:`~torchrl.envs.TensorDictPrimer` declaring the recurrent state to the env."""
        from torchrl.envs import TensorDictPrimer

        c = self.net.config
        return TensorDictPrimer(
            {
                HIDDEN_KEY: Unbounded(shape=(self.max_nodes, c.rnn_hidden)),
                OUT_KEY: Unbounded(shape=(self.max_nodes, c.out_state)),
            },
            expand_specs=True,
        )

    def forward(self, tensordict: TensorDictBase) -> TensorDictBase:
        if self.recurrent_mode:
            return self._forward_sequence(tensordict)
        return self._forward_step(tensordict)

    def _inputs(self, td: TensorDictBase, lead: int):
        """Inputs flattened to ``lead`` leading dims taken from ``td.batch_size``."""
        nb = td.batch_dims
        shape = td.batch_size[:nb - lead + 1].numel(), *td.batch_size[nb - lead + 1:]

        def get(key):
            x = td.get(key, None)
            return None if x is None else x.reshape(*shape, *x.shape[nb:])

        obs = flatten_observation(*(get(k) for k in OBS_KEYS),
                                  get(MEMORY_KEY) if self.net.uses_memory else None)
        tree = {f: get((FORMULA_KEY, f)) for f in TREE_FIELDS}
        hidden, out, is_init = get(HIDDEN_KEY), get(OUT_KEY), get("is_init")
        if hidden is not None and is_init is None:
            raise KeyError("PlannerTrunk needs 'is_init' (add torchrl.envs.InitTracker to the env)")
        return obs, tree, hidden, out, is_init

    def _forward_step(self, td: TensorDictBase) -> TensorDictBase:
        obs, tree, hidden, out, is_init = self._inputs(td, lead=1)
        sched = self.net.schedule(*(tree[f] for f in TREE_FIELDS))
        emb, hidden, out = self.net.step(obs, sched, hidden, out, is_init)
        b = td.batch_size
        td.set(EMBED_KEY, emb.reshape(*b, -1))
        td.set(("next", HIDDEN_KEY), hidden.reshape(*b, *hidden.shape[1:]))
        td.set(("next", OUT_KEY), out.reshape(*b, *out.shape[1:]))
        return td

    def _forward_sequence(self, td: TensorDictBase) -> TensorDictBase:
        if td.batch_dims == 0:
            raise ValueError("recurrent mode needs a tensordict with a time dimension")
        squeeze = td.batch_dims == 1
        view = td.unsqueeze(0) if squeeze else td
        obs, tree, hidden, out, is_init = self._inputs(view, lead=2)
        emb, hs, os_ = self.net.unroll(
            obs, tree,
            None if hidden is None else hidden[:, 0],
            None if out is None else out[:, 0],
            is_init,
        )
        b = td.batch_size
        td.set(EMBED_KEY, emb.reshape(*b, -1))
        td.set(("next", HIDDEN_KEY), hs.reshape(*b, *hs.shape[2:]))
        td.set(("next", OUT_KEY), os_.reshape(*b, *os_.shape[2:]))
        return td


class PlannerActorCritic(ActorValueOperator):
    """:class:`ActorValueOperator` of the planner: trunk, policy head, value head.

    Differs from the base class in :meth:`get_value_operator`, whose output is only
    ``state_value``: it leaves the stored recurrent state alone, and under
    ``GAE(..., skip_existing=True)`` it is skipped when values are already present (the
    step-by-step value workaround of ``docs``/torchrl notes).
    """

    @property
    def trunk(self) -> PlannerTrunk:
        return self.module[0]

    def make_tensordict_primer(self):
        """The trunk's primer (:meth:`PlannerTrunk.make_tensordict_primer`)."""
        return self.trunk.make_tensordict_primer()

    def get_value_operator(self) -> TensorDictSequential:
        return TensorDictSequential(self.module[0], self.module[2],
                                    selected_out_keys=["state_value"])


def make_planner_actor_critic(net: CompositionalPlanner, max_nodes: int,
                              action: str = "categorical", action_spec=None,
                              default_recurrent_mode: bool = False) -> PlannerActorCritic:
    """Trunk + policy head + value head as a TorchRL :class:`ActorValueOperator`.

    Args:
        net: the planner network (its ``actor``/``critic`` layers become the heads).
        max_nodes: ``M`` of the env's formula tensors.
        action: ``"categorical"`` (``action [*]`` int64, CraftEnv's default) or ``"one_hot"``
            (``action [*, 5]``, for ``CraftEnv(one_hot_actions=True)``).
        action_spec: the env's action spec (optional).

    ``.get_policy_operator()`` is a :class:`ProbabilisticActor` writing ``logits``, ``action``
    and ``action_log_prob`` (and the next recurrent state); ``.get_value_operator()`` writes
    ``state_value``. Append ``.make_tensordict_primer()`` to the env.
    """
    dists = {"categorical": Categorical, "one_hot": OneHotCategorical}
    if action not in dists:
        raise ValueError(f"action must be one of {sorted(dists)}, got {action!r}")
    trunk = PlannerTrunk(net, max_nodes, default_recurrent_mode=default_recurrent_mode)
    policy = ProbabilisticActor(
        TensorDictModule(net.actor, in_keys=[EMBED_KEY], out_keys=["logits"]),
        in_keys=["logits"],
        out_keys=["action"],
        spec=action_spec,
        distribution_class=dists[action],
        return_log_prob=True,
    )
    value = ValueOperator(net.critic, in_keys=[EMBED_KEY])
    return PlannerActorCritic(trunk, policy, value)
