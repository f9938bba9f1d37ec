"""The parser actor with its sampling schedule as state, so that collector workers follow it.

A schedule (ε-dithering, the curriculum's length budget) changes between batches. Held in
``distribution_kwargs`` it would change only the trainer's copy of the actor; here it lives in
two buffers, which ``collector.update_policy_weights_()`` ships with the weights, and every
copy applies them before it samples.

>>> from ltl_torchrl.models import Parser, ParserConfig, WordVocab, make_parser_actor
>>> p = Parser(WordVocab.build(["get the apple"]), ParserConfig(glove=False))
>>> actor = ScheduledActor(make_parser_actor(p, max_len=7), epsilon=0.15, budget=5)
>>> actor.set_schedule(epsilon=0.05, budget=9)
>>> float(actor.epsilon), int(actor.budget), {"epsilon", "budget"} <= set(actor.state_dict())
(0.05, 9, True)
"""

from __future__ import annotations

import torch
from tensordict import TensorDictBase
from tensordict.nn import TensorDictModuleBase
from torchrl.modules import ProbabilisticActor

from ltl_torchrl.models.parser_actor import set_sampling

__all__ = ["ScheduledActor"]


class ScheduledActor(TensorDictModuleBase):
    """``actor`` (from :func:`~ltl_torchrl.models.parser_actor.make_parser_actor`) sampling with the
    buffers ``epsilon`` and ``budget`` (0: no cap beyond ``max_len``); writes only ``action``
    (and ``action_log_prob``)."""

    def __init__(self, actor: ProbabilisticActor, epsilon: float = 0.0, budget: int = 0):
        super().__init__()
        self.actor = actor
        self.in_keys = list(actor.in_keys)
        self.out_keys = [k for k in actor.out_keys if k in ("action", "action_log_prob")]
        self.register_buffer("epsilon", torch.tensor(float(epsilon), dtype=torch.float64))
        self.register_buffer("budget", torch.tensor(int(budget)))
        self._apply_schedule()

    def set_schedule(self, epsilon: float, budget: int) -> None:
        """The schedule of the next batches (workers: after ``update_policy_weights_``)."""
        self.epsilon.fill_(float(epsilon))
        self.budget.fill_(int(budget))
        self._apply_schedule()

    def _apply_schedule(self) -> None:
        set_sampling(self.actor, epsilon=float(self.epsilon), budget=int(self.budget) or None)

    def forward(self, tensordict: TensorDictBase) -> TensorDictBase:
        """Sample into ``tensordict``; the encoder's outputs stay out of the batch (they are
        recomputed where needed, and need not cross process boundaries)."""
        self._apply_schedule()
        out = self.actor(tensordict.select(*self.in_keys))
        return tensordict.update(out.select(*self.out_keys))
