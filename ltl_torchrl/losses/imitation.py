"""Imitation of the oracle: the planner's warm start before A2C/PPO (beyond the paper).

The oracle (:mod:`ltl_torchrl.data.oracle`) labels states of the world with the actions that
begin a shortest satisfying continuation (``optimal``) and its length (``distance``): the
states of its own demonstrations (behaviour cloning; one label per state, the action it took)
and the states the planner itself visits (DAgger; every tied action). One imitation step
replays a batch of executions in the world and fits the planner to those labels,
teacher-forced and unrolled through time from a zero state (so its memory is trained, which
truncated A2C gradients do not do)::

    L = - mean_t log Σ_{a ∈ optimal_t} π_θ(a | formula, o_≤t)          # loss_imitation
        + c_v mean_t (V_θ(o_≤t) - γ^(distance_t - 1))^2              # loss_critic

The value target is the discounted return of the oracle from that state (its one +1 reward
comes ``distance_t`` steps later), which gives the critic a start for the reinforcement learning
that follows; it trains the critic head only (the trunk's embedding is detached for it), since
a shared-trunk critic term slowed the imitation measurably. States without a label (past an
execution's end, or from which the formula cannot be satisfied any more) are left out.

Rows are a TensorDict made by :func:`ltl_torchrl.train.planner.utils.make_demos` or
:func:`~ltl_torchrl.train.planner.utils.dagger_rows`: ``grid``, ``agent``, ``facing`` (the
start layout), ``action [N, T]`` (the actions replayed, padded), ``length [N]``,
``optimal [N, T, 5]``, ``distance [N, T]`` and the formula's ``"formula"`` tree fields.
"""

from __future__ import annotations

import torch
from tensordict import TensorDict, TensorDictBase
from torch import Tensor
from torchrl.objectives import LossModule

from ltl_torchrl.envs.formula_tensors import FORMULA_KEY
from ltl_torchrl.models.planner import CompositionalPlanner
from ltl_torchrl.models.planner_api import replay_observations, teacher_forced

IMITATION_KEYS = ("loss_imitation", "loss_critic")


class PlannerImitation(LossModule):
    """Teacher-forced negative log-likelihood of oracle actions, plus a critic regression."""

    def __init__(self, net: CompositionalPlanner, gamma: float = 0.9, critic_coeff: float = 0.5):
        super().__init__()
        self.net = net
        self.gamma = gamma
        self.critic_coeff = critic_coeff

    def forward(self, td: TensorDictBase) -> TensorDict:
        t_len = int(td["length"].max())
        actions = td["action"][:, :t_len]
        optimal, distance = td["optimal"][:, :t_len], td["distance"][:, :t_len]
        obs = replay_observations(td["grid"], td["agent"], td["facing"], actions,
                                  memory=self.net.uses_memory)
        emb = teacher_forced(self.net, obs, td[FORMULA_KEY])
        logp = torch.log_softmax(self.net.actor(emb), -1)
        value = self.net.critic(emb.detach())  # the critic fits on the policy's features
        mask = distance > 0  # [N, T]
        nll = -torch.logsumexp(logp.masked_fill(~optimal, -torch.inf), -1).masked_fill(~mask, 0)
        target = self.gamma ** (distance - 1).clamp(min=0).float()
        critic = (value[..., 0] - target).pow(2)
        accuracy = optimal.gather(-1, logp.argmax(-1, keepdim=True))[..., 0].float()
        return TensorDict({
            "loss_imitation": _masked_mean(nll, mask),
            "loss_critic": self.critic_coeff * _masked_mean(critic, mask),
            "accuracy": _masked_mean(accuracy, mask).detach(),
        }, [])


def _masked_mean(x: Tensor, mask: Tensor) -> Tensor:
    return (x * mask).sum() / mask.sum().clamp(min=1)


def length_batches(length: Tensor, batch_size: int, generator: torch.Generator) -> list[Tensor]:
    """One epoch of row indices in batches of similar demonstration length (random order of
    batches, random ties): padding to a batch's longest demonstration then wastes little."""
    noise = torch.rand(len(length), generator=generator)
    order = torch.argsort(length.float() + noise)  # by length, ties shuffled
    batches = list(order.split(batch_size))
    perm = torch.randperm(len(batches), generator=generator).tolist()
    return [batches[i] for i in perm]
