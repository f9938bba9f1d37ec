"""How the IML memory of weak supervision is seeded and ranked (``trainer.weak``): mined and
beam-searched formulas, and ranks that add ``λ log p(x | z)`` of a describer or of the
word-alignment lexicon to ``log R``."""

from __future__ import annotations

import math
from collections.abc import Sequence

import torch

from ltl_torchrl.envs.parse_env import FormulaRewards
from ltl_torchrl.losses.iml import Prior, PseudoGold
from ltl_torchrl.ltl import Formula, Vocabulary
from ltl_torchrl.ltl.mining import mine
from ltl_torchrl.ltl.tokens import PAD
from ltl_torchrl.models.describer import Describer
from ltl_torchrl.models.lexicon import Lexicon
from ltl_torchrl.models.parser import Parser
from ltl_torchrl.trainer.parser_config import Config


def describer_prior(describer: Describer, vocab: Vocabulary, tokens: torch.Tensor,
                    max_len: int, chunk: int = 1024) -> Prior:
    """``prior(commands, formulas)``: ``[N]`` ``log p(x | z)`` under the describer in eval
    mode; ``tokens`` are the commands' word ids."""

    @torch.no_grad()
    def prior(commands: list[int], formulas: list[Formula]) -> torch.Tensor:
        was = describer.training
        describer.eval()
        logp = []
        try:
            for j in range(0, len(formulas), chunk):
                z = torch.as_tensor(vocab.encode_batch(formulas[j: j + chunk], max_len + 1))
                x = tokens[commands[j: j + chunk]]
                logp.append(describer.log_prob(z, x[:, : int((x != PAD).sum(-1).max())]))
        finally:
            describer.train(was)
        return torch.cat(logp)

    return prior


def mine_round(memory: PseudoGold, rewards: FormulaRewards, cfg: Config,
               named_sets: Sequence[Sequence[str]], rank=None) -> dict[str, float]:
    """Offer every command's ``weak.mine`` smallest mined formulas (``ltl.mine``: first
    satisfied at the end of each of its demonstrations) to the memory, rewarded; first, the
    ``weak.mine`` smallest over the atoms its words name (``named_sets[c]``, from
    ``atom_names``) that use all of them (a full memory admits a tie in reward first come,
    first kept). Counts for the logs."""
    w = cfg.weak
    options = dict(max_terms=w.mine_terms, limit=w.mine, max_size=cfg.model.max_len,
                   constructions=w.mine_constructions)
    cs: list[int] = []
    fs: list[Formula] = []
    for c, traces in enumerate(rewards.traces):
        atoms = named_sets[c]
        found = mine(traces, atoms, cover=True, **options) if atoms else []
        found += [f for f in mine(traces, **options) if f not in found]
        cs += [c] * len(found)
        fs += found
    print(f"mining: {len(fs)} formulas for {len(rewards.traces)} commands, scoring them",
          flush=True)
    added = memory.update(cs, fs, rewards(cs, fs), rank) if fs else 0
    return {"mined": float(len(fs)), "mine_added": float(added)}


@torch.no_grad()
def beam_round(memory: PseudoGold, rewards: FormulaRewards, parser: Parser, tokens: torch.Tensor,
               lengths: torch.Tensor, width: int, rank=None, batch_size: int = 128
               ) -> dict[str, float]:
    """Offer the ``width`` formulas of the parser's beam over every command to the memory,
    rewarded: what the parser learned from the commands it reads well, proposed for the long
    ones that sampling and mining rarely reach (docs/spec.md §5.6); a formula that ties the
    reward of one the memory holds replaces it when the rank scores it higher. Counts for the
    logs."""
    was = parser.training
    parser.eval()
    cs: list[int] = []
    fs: list[Formula] = []
    try:
        for i in range(0, len(tokens), batch_size):
            n = lengths[i: i + batch_size]
            enc = parser.encode(tokens[i: i + batch_size, : int(n.max())].to(parser.device), n)
            ids, scores = parser.beam(enc, width=width)
            for k, (row, row_scores) in enumerate(zip(ids.tolist(), scores.tolist(),
                                                      strict=True)):
                for t, s in zip(row, row_scores, strict=True):
                    if s > -math.inf:
                        cs.append(i + k)
                        fs.append(parser.formulas.decode(t))
    finally:
        parser.train(was)
    added = memory.update(cs, fs, rewards(cs, fs), rank, ties=True) if fs else 0
    return {"beamed": float(len(fs)), "beam_added": float(added)}


def prior_rank(prior: Prior, lam: float):
    """``score(commands, formulas, rewards)`` for :class:`PseudoGold`: ``log R + λ prior`` of
    accepted formulas (``prior``: :func:`describer_prior` or :func:`lexicon_prior`)."""
    return lambda commands, formulas, rewards: (torch.tensor(rewards).log()
                                                + lam * prior(commands, formulas))


def lexicon_prior(lexicon: Lexicon, words: Sequence[Sequence[int]]) -> Prior:
    """``prior(commands, formulas)``: ``[N]`` ``log p(x | z)`` under ``lexicon``; ``words`` are
    the commands' word ids."""
    return lambda commands, formulas: lexicon.log_prob([words[c] for c in commands], formulas)


def fit_lexicon(lexicon: Lexicon, memory: PseudoGold, words: Sequence[Sequence[int]]) -> None:
    """EM of ``lexicon`` on the memory: each remembered command means one of the formulas that
    tie its best reward (``PseudoGold.tied``), words shared across commands decide which."""
    commands = sorted(memory.memory)
    lexicon.fit([words[c] for c in commands], [memory.tied(c) for c in commands])
