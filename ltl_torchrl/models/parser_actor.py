"""The parser as a TorchRL actor (docs/spec.md §5.4): the whole formula is one action.

:class:`FormulaDistribution` samples autoregressively (masked, ε-dithered) and teacher-forces in
``log_prob``; :func:`make_parser_actor` wraps a :class:`~.parser.Parser` as a
``ProbabilisticActor`` over it, for ``envs.parse_env.ParseEnv``.
"""

from __future__ import annotations

import math
from collections.abc import Sequence

import torch
from tensordict.nn import InteractionType, TensorDictModule
from torch import Tensor, nn
from torch.distributions import Distribution
from torchrl.modules import ProbabilisticActor

from ltl_torchrl.models.encoder import Encoded
from ltl_torchrl.models.parser import Parser


class FormulaDistribution(Distribution):
    """A distribution over whole post-order token sequences ``[*B, max_len + 1]``.

    ``sample()`` decodes autoregressively under the mask (with ε-dithering), ``log_prob``
    teacher-forces ``log p(z | x)`` (differentiable), ``mode``/``deterministic_sample``
    decode greedily. Built by ``ProbabilisticActor`` from the encoder entries of a tensordict.

    ``budget`` (≤ ``max_len``) caps the length of sampled formulas (a curriculum), which are
    still padded to ``max_len + 1`` ids; ``log_prob`` always scores under ``max_len``.
    """

    arg_constraints: dict = {}
    has_rsample = False

    def __init__(self, memory: Tensor, memory_mask: Tensor, memory_final: Tensor, *,
                 parser: Parser, max_len: int | None = None, epsilon: float = 0.0,
                 budget: int | None = None):
        batch = memory.shape[:-2]
        t, m = memory.shape[-2:]
        self.parser, self.epsilon = parser, epsilon
        self.max_len = int(max_len or parser.config.max_len)
        self.budget = min(int(budget or self.max_len), self.max_len)
        self.enc = Encoded(memory.reshape(-1, t, m), memory_mask.reshape(-1, t),
                           memory_final.reshape(-1, *memory_final.shape[-2:]).transpose(0, 1))
        super().__init__(batch_shape=batch, event_shape=torch.Size([self.max_len + 1]),
                         validate_args=False)

    def _shape(self, tokens: Tensor, sample_shape: torch.Size) -> Tensor:
        k = math.prod(sample_shape)
        n = self.enc.memory.shape[0]
        tokens = nn.functional.pad(tokens, (0, self.max_len + 1 - tokens.shape[-1]))  # PAD=0
        tokens = tokens.reshape(n, k, -1).transpose(0, 1)  # [k, N, S]
        return tokens.reshape(*sample_shape, *self.batch_shape, -1)

    @torch.no_grad()
    def sample(self, sample_shape: torch.Size | Sequence[int] = ()) -> Tensor:
        sample_shape = torch.Size(sample_shape)
        dec = self.parser.sample(self.enc, math.prod(sample_shape), self.budget, self.epsilon)
        return self._shape(dec.tokens, sample_shape)

    @property
    def mode(self) -> Tensor:
        with torch.no_grad():
            return self._shape(self.parser.greedy(self.enc, self.max_len).tokens, torch.Size())

    @property
    def deterministic_sample(self) -> Tensor:
        return self.mode

    def log_prob(self, value: Tensor) -> Tensor:
        lead = value.shape[: value.dim() - 1 - len(self.batch_shape)]
        k = math.prod(lead)
        flat = value.reshape(k, -1, value.shape[-1]).transpose(0, 1).reshape(-1, value.shape[-1])
        enc = self.enc.repeat(k) if k > 1 else self.enc
        lp = self.parser.formula_log_prob(enc, flat, self.max_len)  # [N * k]
        return lp.reshape(-1, k).transpose(0, 1).reshape(*lead, *self.batch_shape)


class _EncoderModule(nn.Module):
    """``tokens [*B, T], length [*B] -> memory [*B, T, M], mask [*B, T], final [*B, L, M]``."""

    def __init__(self, parser: Parser):
        super().__init__()
        self.parser = parser

    def forward(self, tokens: Tensor, length: Tensor) -> tuple[Tensor, Tensor, Tensor]:
        lead, t = tokens.shape[:-1], tokens.shape[-1]
        enc = self.parser.encode(tokens.reshape(-1, t), length.reshape(-1))
        final = enc.final.transpose(0, 1)  # [N, L, M]
        return (enc.memory.reshape(*lead, t, -1), enc.mask.reshape(*lead, t),
                final.reshape(*lead, *final.shape[1:]))


def make_parser_actor(parser: Parser, max_len: int | None = None, epsilon: float = 0.0,
                      spec=None, budget: int | None = None, return_log_prob: bool = True
                      ) -> ProbabilisticActor:
    """``ProbabilisticActor`` reading ``tokens``/``length`` and writing ``action`` (the formula
    ids) and ``action_log_prob``; every ``actor.get_dist(td).log_prob(td["action"])`` is the
    teacher-forced ``log p(z | x)``. Schedules change ``epsilon`` and ``budget`` between
    batches with :func:`set_sampling`. ``return_log_prob=False`` skips the teacher-forced
    ``action_log_prob`` at collection (losses that recompute it with gradients don't need it).

    >>> from ltl_torchrl.envs.parse_env import FormulaRewards, ParseEnv
    >>> p = Parser(WordVocab.build(["get the apple"]), ParserConfig(glove=False))
    >>> env = ParseEnv([p.words.encode("get the apple")], FormulaRewards([[[set()]]]),
    ...                max_len=7, batch_size=[1, 4], seed=0)
    >>> td = env.rollout(1, make_parser_actor(p, max_len=7, epsilon=0.15))
    >>> td["action"].shape, td["action_log_prob"].shape
    (torch.Size([1, 4, 1, 8]), torch.Size([1, 4, 1]))
    """
    keys = ["memory", "memory_mask", "memory_final"]
    module = TensorDictModule(_EncoderModule(parser), in_keys=["tokens", "length"],
                              out_keys=keys)
    return ProbabilisticActor(
        module, in_keys=keys, out_keys=["action"], spec=spec,
        distribution_class=FormulaDistribution,
        distribution_kwargs={"parser": parser, "max_len": max_len, "epsilon": epsilon,
                             "budget": budget},
        return_log_prob=return_log_prob, default_interaction_type=InteractionType.RANDOM,
    )


def set_sampling(actor: ProbabilisticActor, **kwargs) -> None:
    """Change the actor's sampling settings (``epsilon``, ``budget``) for the next batches."""
    unknown = set(kwargs) - {"epsilon", "budget"}
    if unknown:
        raise ValueError(f"unknown sampling settings {sorted(unknown)} (epsilon, budget)")
    actor.module[-1].distribution_kwargs.update(kwargs)
