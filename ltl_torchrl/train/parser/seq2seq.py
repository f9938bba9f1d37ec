"""``method=seq2seq``: the end-to-end language-to-action baseline (Appendix D), teacher-forced
on the demonstrations; model selection on validation Plan of greedy episodes."""

from __future__ import annotations

from collections.abc import Sequence

import torch
from tensordict import TensorDict

from ltl_torchrl.data import Command
from ltl_torchrl.envs import world as W
from ltl_torchrl.envs.actions import pad_actions
from ltl_torchrl.envs.maps import maps_to_layout
from ltl_torchrl.ltl import accepts, ground
from ltl_torchrl.models import WordVocab
from ltl_torchrl.models.seq2seq import Seq2SeqAgent
from ltl_torchrl.train.parser.config import Config, load_splits
from ltl_torchrl.train.parser.loop import dataset_epochs, fit_epochs, trim_padding


def demo_dataset(agent: Seq2SeqAgent, commands: Sequence[Command]) -> TensorDict:
    """One row per (command, demonstration): sentence ids, start map, padded actions."""
    rows = [(c, d) for c in commands for d in c.demos]
    tokens, length = agent.words.encode_batch([c.sentence for c, _ in rows],
                                              agent.config.max_words)
    grid, agent_pos, facing = maps_to_layout([d.map for _, d in rows])
    actions = pad_actions([d.actions for _, d in rows], W.HORIZON)
    n_actions = torch.tensor([len(d.actions) for _, d in rows])
    return TensorDict(tokens=tokens, length=length, grid=grid, agent=agent_pos, facing=facing,
                      actions=actions, n_actions=n_actions, batch_size=[len(rows)])


def seq2seq_plan(agent: Seq2SeqAgent, commands: Sequence[Command]) -> dict[str, float]:
    """Plan: fraction of (command, demo map) episodes whose greedy trace satisfies the
    grounded true formula."""
    rows = [(c, d) for c in commands for d in c.demos]
    out = agent.rollout([c.sentence for c, _ in rows], [d.map for _, d in rows])
    ok = [accepts(ground(c.parsed), tr) for (c, _), tr in zip(rows, out["traces"], strict=True)]
    return {"plan": sum(ok) / max(len(ok), 1)}


def train_seq2seq(cfg: Config) -> dict:
    """``J = -Σ_t log p(a_t | x, a_<t, o_≤t)`` over demo actions then ``stop`` (Appendix D).

    Selection: the epoch with the best validation Plan.
    """
    train, val = load_splits(cfg, need_formula=True)
    agent = Seq2SeqAgent(WordVocab.build(c.sentence for c in train), cfg.seq2seq)
    print(agent.init_embeddings())
    data = demo_dataset(agent, train)

    def loss(b: TensorDict) -> dict:
        b = trim_padding(b)
        h = int(b["n_actions"].max())
        return {"loss_nll": agent.nll(b["tokens"], b["length"],
                                      (b["grid"], b["agent"], b["facing"]),
                                      b["actions"][:, :h], b["n_actions"])}

    return fit_epochs(cfg, agent, dataset_epochs(cfg, agent, data, loss),
                      lambda: seq2seq_plan(agent, val),
                      lambda m: (m["plan"],))


__all__ = ["demo_dataset", "seq2seq_plan", "train_seq2seq"]
