"""A2C for the recurrent compositional planner: advantages from stored states, TorchRL's loss.

For a batch of ``N`` rows by ``T`` steps collected with the policy ``π_θ`` (rows restart their
episode wherever ``is_init`` is set), one A2C step is:

1. **Values from the stored recurrent states** (no gradient). The collector stored, at every step,
   the planner state ``h_t`` that the policy read and the state ``h_{t+1}`` it wrote
   (``("next", "planner_hidden" / "planner_out")``). Running the network *one step* from those
   gives exactly the values the policy saw (``V_t`` is taken as is when the collector's
   policy already wrote ``state_value``: :meth:`PlannerA2C.collector_policy`)::

       V_t     = V_θ(o_t,     h_t)          # state_value             [N, T, 1]
       V_{t+1} = V_θ(o_{t+1}, h_{t+1})      # ("next", "state_value") [N, T, 1]

   Inside a row, ``(o_{t+1}, h_{t+1})`` *is* the input of step ``t + 1`` unless the episode
   ended at ``t``, so ``V_{t+1}`` is read from ``state_value[:, t + 1]``; only the last column
   and the episode ends are run again (on the stored ``"next"`` entries).
   (TorchRL's GAE would otherwise re-run a recurrent critic over the batch without resetting at
   episode boundaries, or crash: a known TorchRL 0.14 pitfall.)

2. **Generalised advantage estimation**, TorchRL's :class:`~torchrl.objectives.value.GAE` with
   ``skip_existing=True`` so it keeps the values of step 1 (``d_t`` = episode ended at ``t``; in
   the task env every end is a termination, time-outs included)::

       δ_t     = r_t + γ (1 - d_t) V_{t+1} - V_t
       Â_t     = δ_t + γ λ (1 - d_t) Â_{t+1}          # "advantage"
       R_t     = Â_t + V_t                             # "value_target"

   optionally standardised over the batch (``normalize_advantage``).

3. **The A2C objective**, TorchRL's :class:`~torchrl.objectives.A2CLoss` on the two heads::

       L = - mean_t[ Â_t log π_θ(a_t | o_≤t) ]                 # loss_objective
           + c_v   mean_t[ (V_θ(o_≤t) - R_t)^2 ]               # loss_critic   (c_v = critic_coeff)
           - c_H   mean_t[ H(π_θ(· | o_≤t)) ]                  # loss_entropy  (c_H = entropy_coeff)

   The planner trunk (the per-formula tree of GRUs) runs *once* per update, with gradients, and
   writes the root embedding; ``A2CLoss`` then reads it through the actor and critic heads, so the
   trunk is not unrolled twice. With ``bptt=True`` the trunk is unrolled over the ``T`` steps of
   each row from the state stored at ``t = 0`` (back-propagation through time inside the batch,
   states zeroed where ``is_init``); with ``bptt=False`` every frame is one step from its stored
   state (gradients stop at the recurrent state, as in the released code's detached GRU state;
   the forward values are the same).

Released settings (Kuo et al. 2020): γ 0.9, λ 0.95, entropy 0.1, value 0.5 (RMSprop lr 1e-3 and
gradient clipping 0.5 live in the trainer's ``optim`` group).

Example:
    >>> from ltl_torchrl.models import CompositionalPlanner, make_planner_actor_critic
    >>> ac = make_planner_actor_critic(CompositionalPlanner(), max_nodes=24)
    >>> a2c = PlannerA2C(ac, A2CConfig())
    >>> # data = next(iter(collector))          # [N, T] from a CraftTaskEnv collector
    >>> # a2c.advantage(data)                   # no grad: state_value, advantage, value_target
    >>> # losses = a2c(data); (losses["loss_objective"] + losses["loss_critic"]
    >>> #                      + losses["loss_entropy"]).backward()
"""

from __future__ import annotations

from dataclasses import dataclass

import torch
from tensordict import TensorDictBase
from tensordict.nn import TensorDictSequential
from torchrl.modules import set_recurrent_mode
from torchrl.objectives import A2CLoss, ClipPPOLoss
from torchrl.objectives.value import GAE

from ltl_torchrl.models.planner_modules import PlannerActorCritic

__all__ = ["LOSS_KEYS", "A2CConfig", "PlannerA2C"]

#: The summed terms of the A2C loss, as ``A2CLoss`` names them.
LOSS_KEYS = ("loss_objective", "loss_critic", "loss_entropy")


@dataclass
class A2CConfig:
    """The ``loss`` config group (defaults: the released settings)."""

    gamma: float = 0.9
    lmbda: float = 0.95
    entropy_coeff: float = 0.1
    critic_coeff: float = 0.5
    loss_critic_type: str = "l2"  # "l2" (the released code's squared error), "smooth_l1", "l1"
    normalize_advantage: bool = False
    bptt: bool = True  # unroll the trunk over the batch's T steps (else one step per frame)
    kind: str = "a2c"  # "a2c": TorchRL A2CLoss; "ppo": ClipPPOLoss (for train.epochs > 1)
    clip_epsilon: float = 0.2  # PPO ratio clipping (kind=ppo)


class PlannerA2C:
    """Advantage estimation and the A2C loss for a :class:`PlannerActorCritic` (module doc).

    Args:
        actor_critic: from :func:`~ltl_torchrl.models.make_planner_actor_critic`.
        cfg: an :class:`A2CConfig`.

    Attributes:
        critic: the value operator (trunk + value head) used for step 1.
        gae: the TorchRL GAE module (step 2).
        loss_module: the TorchRL ``A2CLoss`` on the two heads (step 3); its ``entropy_coeff``
            buffer can be scheduled (``loss_module.entropy_coeff.fill_(c)``).
    """

    def __init__(self, actor_critic: PlannerActorCritic, cfg: A2CConfig):
        self.cfg = cfg
        self.actor_critic = actor_critic
        self.trunk = actor_critic.trunk
        self.critic = actor_critic.get_value_operator()
        self.gae = GAE(
            gamma=cfg.gamma,
            lmbda=cfg.lmbda,
            value_network=self.critic,
            skip_existing=True,
            average_gae=cfg.normalize_advantage,
        )
        policy_head, value_head = actor_critic.module[1], actor_critic.module[2]
        if cfg.kind not in ("a2c", "ppo"):
            raise ValueError(f"loss.kind must be 'a2c' or 'ppo', got {cfg.kind!r}")
        common = dict(entropy_coeff=cfg.entropy_coeff, critic_coeff=cfg.critic_coeff,
                      loss_critic_type=cfg.loss_critic_type)
        if cfg.kind == "ppo":  # same heads; the ratio to the collected action_log_prob
            self.loss_module = ClipPPOLoss(
                policy_head, value_head, clip_epsilon=cfg.clip_epsilon,
                normalize_advantage=False,  # done once per batch by GAE (average_gae)
                **common,
            )
            self.loss_module.set_keys(sample_log_prob="action_log_prob")
        else:
            self.loss_module = A2CLoss(policy_head, value_head, **common)

    @torch.no_grad()
    def advantage(self, data: TensorDictBase) -> TensorDictBase:
        """Steps 1–2 on a ``[N, T]`` batch, in place: ``state_value``, ``("next",
        "state_value")``, ``advantage`` and ``value_target`` (all ``[N, T, 1]``)."""
        with set_recurrent_mode(False):  # one step per frame, from the stored states
            value = data.get("state_value", None)  # written by the collector's policy, if any
            if value is None:
                value = self.critic(data.select(*self.critic.in_keys, strict=False))[
                    "state_value"]
            next_value = torch.zeros_like(value)  # [N, T, 1]
            next_value[:, :-1] = value[:, 1:]  # the next frame of the row ...
            rerun = data["next", "done"].clone()  # ... except where the episode ended
            rerun[:, -1] = True  # ... and after the last column
            rows = rerun.squeeze(-1)
            nxt = data["next"][rows].select(*self.critic.in_keys, strict=False)
            next_value[rows] = self.critic(nxt)["state_value"]
        data.set("state_value", value)
        data.set(("next", "state_value"), next_value)
        self.gae(data)
        return data

    def collector_policy(self) -> TensorDictSequential:
        """The policy for collectors that also writes ``state_value`` (the value head reads the
        root embedding the policy head reads): step 1 then runs the trunk only for the
        episode ends and the last column, not for every frame again."""
        return TensorDictSequential(*self.actor_critic.module)

    @property
    def update_keys(self) -> list:
        """The entries step 3 reads from a batch (the trunk's inputs, the action and step 2's
        outputs): ``data.select(*a2c.update_keys, strict=False)`` before splitting a batch into
        minibatches gives the same losses without copying the stored ``"next"`` states."""
        keys = [*self.trunk.in_keys, "action", "action_log_prob", "advantage", "value_target",
                "state_value"]
        return list(dict.fromkeys(keys))

    def __call__(self, data: TensorDictBase) -> TensorDictBase:
        """Step 3 on a ``[N, T]`` batch that went through :meth:`advantage`.

        Returns ``A2CLoss``'s tensordict: ``loss_objective``, ``loss_critic``, ``loss_entropy``
        (scalars with gradients; their sum is the loss) and ``entropy`` (detached).
        """
        if self.cfg.bptt:
            batch = data.clone(False)
            with set_recurrent_mode(True):  # unroll over T from the state stored at t = 0
                self.trunk(batch)
        else:
            batch = data.reshape(-1)  # [N * T] frames, each one step from its stored state
            with set_recurrent_mode(False):
                self.trunk(batch)
        return self.loss_module(batch)
