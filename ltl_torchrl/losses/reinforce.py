"""REINFORCE for the parser over :class:`~ltl_torchrl.envs.parse_env.ParseEnv` batches.

``J = J_RL + α J_GEN`` (docs/spec.md §5.7) with
``J_RL = -mean_{b,k} (R_bk - b_bk) log p(z_bk | x_b)``: TorchRL's
:class:`~torchrl.objectives.ReinforceLoss` on the ``[B, K]`` one-step batch a collector returns
(``B`` commands, ``K`` formulas each), plus the generator's ``J_GEN``. Baselines
(``baseline``):

- ``"mean"`` — the mean reward of the command's *other* ``K - 1`` samples (leave-one-out:
  unbiased, no parameters);
- ``"learned"`` — ``V(command)``, one scalar per training command (:class:`CommandBaseline`)
  regressed on the rewards by the loss's ``loss_value``.
"""

from __future__ import annotations

import torch
from tensordict import TensorDictBase
from tensordict.nn import TensorDictModule
from torch import nn
from torchrl.objectives import LossModule, ReinforceLoss

from ltl_torchrl.losses.supervised import GeneratorLoss
from ltl_torchrl.models.parser import Parser

BASELINES = ("mean", "learned")


class CommandBaseline(nn.Module):
    """``V(command)``: a learned expected reward per training command (starts at 0)."""

    def __init__(self, num_commands: int):
        super().__init__()
        self.value = nn.Embedding(num_commands, 1)
        nn.init.zeros_(self.value.weight)

    def forward(self, command: torch.Tensor) -> torch.Tensor:
        return self.value(command)


def leave_one_out(reward: torch.Tensor) -> torch.Tensor:
    """``R - mean of the other samples`` along dim 1 (``[B, K, ...]``, ``K >= 2``)."""
    k = reward.shape[1]
    if k < 2:
        raise ValueError("the leave-one-out baseline needs at least 2 samples per command")
    return reward - (reward.sum(1, keepdim=True) - reward) / (k - 1)


class ParserReinforce(LossModule):
    """``loss_actor`` (+ ``loss_value`` with the learned baseline) + ``loss_gen``.

    Input: the ``[B, K]`` (or ``[B, K, 1]``: one env step) tensordict of a ``ParseEnv``
    rollout — ``tokens``, ``length``, ``command``, ``action`` and ``("next", "reward")``.

    Args:
        actor: the parser's ``ProbabilisticActor`` (``models.make_parser_actor``).
        parser: the same parser (for the generator term).
        num_commands: training commands (the learned baseline's table size).
        baseline: ``"mean"`` or ``"learned"``.
        gen_coeff: α of ``J_GEN`` (0: none); change ``self.gen.gen_coeff`` to schedule it.
    """

    def __init__(self, actor, parser: Parser, num_commands: int, baseline: str = "mean",
                 gen_coeff: float = 0.0):
        super().__init__()
        if baseline not in BASELINES:
            raise ValueError(f"baseline={baseline!r} is not one of {', '.join(BASELINES)}")
        self.baseline = baseline
        self.critic = TensorDictModule(CommandBaseline(num_commands), in_keys=["command"],
                                       out_keys=["state_value"])
        self.reinforce = ReinforceLoss(actor, self.critic, functional=False,
                                       loss_critic_type="l2")
        self.gen = GeneratorLoss(parser, gen_coeff) if parser.generator is not None else None

    def forward(self, td: TensorDictBase) -> TensorDictBase:
        if td.batch_dims == 3:  # [B, K, 1] from a collector: drop the time dimension
            td = td[..., 0]
        td = td.clone(False)
        reward = td.get(("next", "reward"))  # [B, K, 1]
        if self.baseline == "mean":
            advantage = leave_one_out(reward)
        else:
            with torch.no_grad():
                advantage = reward - self.critic(td.select("command"))["state_value"]
        td.set("advantage", advantage)
        td.set("value_target", reward)
        out = self.reinforce(td)
        if self.baseline == "mean":
            out = out.exclude("loss_value")
        out.set("reward", reward.mean().detach())
        out.set("advantage_abs", advantage.abs().mean().detach())
        if self.gen is not None and self.gen.gen_coeff > 0:
            first = td[:, 0]  # one sentence per command
            out.update(self.gen(first))
        return out
