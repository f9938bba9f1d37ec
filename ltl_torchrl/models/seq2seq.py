"""The end-to-end language-to-action baseline of the paper's Appendix D (no formula at all).

A 2-layer LSTM encodes the sentence; a 2-layer LSTM decoder, started from the encoder's final
state, emits one action per step from ``[emb(previous action); Linear(observation)]`` (the
planner's 207-d observation: window, inventory, facing). A sixth output, ``stop``, ends the
episode (the demonstrations end when the command is satisfied, so the model learns when to
stop); training is teacher-forced on the demonstrations (``nll``), testing runs greedily in the
Craft world (``rollout``) and is scored by Plan against the grounded true formula.

>>> from ltl_torchrl.envs import Map
>>> agent = Seq2SeqAgent(WordVocab.build(["get the apple"]), Seq2SeqConfig(glove=False))
>>> m = Map(agent=(3, 3), facing="up", objects={"apple": (2, 3)})
>>> out = agent.rollout(["get the apple"], [m])
>>> len(out["traces"][0]) == len(out["actions"][0]) + 1
True
"""

from __future__ import annotations

import dataclasses
from collections.abc import Mapping, Sequence
from typing import Any

import torch
from torch import Tensor, nn

from ltl_torchrl.envs import world as W
from ltl_torchrl.envs.maps import Map, maps_to_layout
from ltl_torchrl.ltl.symbols import ACTIONS, PROPOSITIONS
from ltl_torchrl.models.encoder import Encoder
from ltl_torchrl.models.planner_arch import flatten_observation
from ltl_torchrl.models.vocab import WordModelCheckpoint, WordVocab, init_glove

KIND = "seq2seq"
STOP = len(ACTIONS)  # output 5
START = STOP + 1  # input token before the first action
OBS_DIM = W.N_CHANNELS * W.VIEW * W.VIEW + W.N_ITEMS + len(W.FACINGS)  # 207


@dataclasses.dataclass
class Seq2SeqConfig:
    emb_dim: int = 50
    hidden: int = 256
    layers: int = 2
    obs_dim: int = 64  # environment features (one linear layer)
    act_emb: int = 16
    dropout: float = 0.2
    max_words: int = 100
    glove: bool = True


class Seq2SeqAgent(WordModelCheckpoint, nn.Module):
    """Sentence -> actions, conditioned on the observation at every step."""

    KIND = KIND
    CONFIG = Seq2SeqConfig

    def __init__(self, words: WordVocab, config: Seq2SeqConfig | None = None):
        super().__init__()
        self.config = cfg = config or Seq2SeqConfig()
        self.words = words
        self.encoder = Encoder(len(words), cfg.emb_dim, cfg.hidden, cfg.layers, cfg.dropout,
                               bidirectional=False)
        self.features = nn.Linear(OBS_DIM, cfg.obs_dim)
        self.act_embed = nn.Embedding(START + 1, cfg.act_emb)
        self.rnn = nn.LSTM(cfg.act_emb + cfg.obs_dim, cfg.hidden, cfg.layers, batch_first=True,
                           dropout=cfg.dropout if cfg.layers > 1 else 0.0)
        self.drop = nn.Dropout(cfg.dropout)
        self.head = nn.Linear(cfg.hidden, STOP + 1)

    def init_embeddings(self) -> str:
        """GloVe rows for the known words when enabled and installed; returns a log line."""
        return init_glove(self.encoder.embed, self.words, self.config.glove)

    @property
    def device(self) -> torch.device:
        return self.head.weight.device

    def _start(self, tokens: Tensor, lengths: Tensor) -> tuple[Tensor, Tensor]:
        h = self.encoder(tokens, lengths).final  # [layers, N, hidden]
        return h.contiguous(), torch.zeros_like(h)

    def _logits(self, obs: Tensor, prev: Tensor, state) -> tuple[Tensor, tuple]:
        x = torch.cat([self.act_embed(prev), torch.relu(self.features(obs))], -1)  # [N, S, *]
        out, state = self.rnn(x, state)
        return self.head(self.drop(out)), state

    def nll(self, tokens: Tensor, lengths: Tensor, layout: Sequence[Tensor], actions: Tensor,
            n_actions: Tensor) -> Tensor:
        """Mean per-step cross-entropy of the demonstrated actions then ``stop``.

        ``layout``: ``(grid [N,7,7], agent [N,2], facing [N])``; ``actions [N, H]`` padded.
        """
        n, h = actions.shape
        world, obs = W.start(*layout)
        feats = []
        for t in range(h + 1):
            feats.append(flatten_observation(obs.window, obs.inventory, obs.facing))
            if t < h:
                world, obs = W.step(world, actions[:, t])
        steps = torch.arange(h + 1, device=actions.device)
        target = torch.cat([actions, torch.zeros(n, 1, dtype=torch.int64)], 1)
        target = torch.where(steps[None] == n_actions[:, None], STOP, target)  # [N, H+1]
        prev = torch.cat([torch.full((n, 1), START, dtype=torch.int64), target[:, :-1]], 1)
        logits, _ = self._logits(torch.stack(feats, 1), prev, self._start(tokens, lengths))
        valid = steps[None] <= n_actions[:, None]
        ce = nn.functional.cross_entropy(logits.transpose(1, 2), target, reduction="none")
        return (ce * valid).sum() / valid.sum()

    @torch.no_grad()
    def rollout(self, sentences: Sequence[str], maps: Sequence[Map | Mapping],
                horizon: int = W.HORIZON) -> dict[str, Any]:
        """Greedy episodes, one per (sentence, map) row: ``actions`` (indices into ACTIONS)
        and ``traces`` (true propositions at steps ``0..len(actions)``)."""
        was = self.training
        self.eval()
        tokens, lengths = self.words.encode_batch(sentences, self.config.max_words)
        maps = [m if isinstance(m, Map) else Map.from_json(m) for m in maps]
        world, obs = W.start(*maps_to_layout(maps))
        n = len(maps)
        state = self._start(tokens, lengths)
        prev = torch.full((n,), START, dtype=torch.int64)
        active = torch.ones(n, dtype=torch.bool)
        acts, props = [], [obs.propositions]
        for t in range(horizon + 1):
            feats = flatten_observation(obs.window, obs.inventory, obs.facing)
            logits, state = self._logits(feats[:, None], prev[:, None], state)
            a = logits[:, 0].argmax(-1)
            if t == horizon:
                a = torch.full_like(a, STOP)
            active &= a != STOP
            if not bool(active.any()):
                break
            world, obs = W.step(world, torch.where(active, a, 0))
            acts.append(torch.where(active, a, -1))
            props.append(obs.propositions)
            prev = a
        self.train(was)
        A = torch.stack(acts, 1).tolist() if acts else [[] for _ in range(n)]
        P = torch.stack(props, 1).tolist()
        actions = [[a for a in row if a >= 0] for row in A]
        traces = [[frozenset(p for p, v in zip(PROPOSITIONS, step, strict=True) if v)
                   for step in P[i][: len(actions[i]) + 1]] for i in range(n)]
        return {"actions": actions, "traces": traces}

    @classmethod
    def from_payload(cls, payload: Mapping[str, Any]) -> Seq2SeqAgent:
        return super().from_payload(payload).eval()
