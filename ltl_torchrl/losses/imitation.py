"""Behaviour cloning of the oracle: the planner's warm start before A2C/PPO (beyond the paper).

The oracle (:mod:`ltl_torchrl.data.oracle`) gives shortest demonstrations of training formulas
on training maps. One imitation step replays a batch of them in the world and fits the planner,
teacher-forced and unrolled through time from a zero state (so its memory is trained, which
truncated A2C gradients do not do)::

    L = - mean_t log π_θ(a*_t | formula, o_≤t)                      # loss_imitation
        + c_v mean_t (V_θ(o_≤t) - γ^(L - 1 - t))^2                  # loss_critic

The value target is the discounted return of the demonstration itself (its one +1 reward comes
at its last step ``L - 1``), which gives the critic a start for the reinforcement learning that
follows; it trains the critic head only (the trunk's embedding is detached for it), since a
shared-trunk critic term slowed the imitation measurably.

Rows are a TensorDict made by :func:`ltl_torchrl.trainer.planner_utils.make_demos`: ``grid``,
``agent``, ``facing`` (the start layout), ``action [N, T]`` (padded), ``length [N]`` and the
formula's ``"formula"`` tree fields.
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
        length = td["length"]
        t_len = int(length.max())
        actions = td["action"][:, :t_len]
        obs = replay_observations(td["grid"], td["agent"], td["facing"], actions)
        emb = teacher_forced(self.net, obs, td[FORMULA_KEY])
        logp = torch.log_softmax(self.net.actor(emb), -1)
        value = self.net.critic(emb.detach())  # the critic fits on the policy's features
        steps = torch.arange(t_len, device=length.device)
        mask = steps < length.unsqueeze(-1)  # [N, T]
        nll = -logp.gather(-1, actions.unsqueeze(-1))[..., 0]
        target = self.gamma ** (length.unsqueeze(-1) - 1 - steps).clamp(min=0).float()
        critic = (value[..., 0] - target).pow(2)
        accuracy = (logp.argmax(-1) == actions).float()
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
