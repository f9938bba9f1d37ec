"""How the IML memory of weak supervision is seeded, ranked and extended
(``train.parser.weak``): mined, parser-ranked, clause-composed and beam-searched formulas,
ranks that add ``λ log p(x | z)`` of a describer or of the word-alignment lexicon to
``log R``, and the recombined commands the parser also learns from."""

from __future__ import annotations

from collections.abc import Sequence, Set

import torch

from ltl_torchrl.data.grammar import tokenize
from ltl_torchrl.envs.parse_env import FormulaRewards
from ltl_torchrl.losses.iml import Prior, PseudoGold
from ltl_torchrl.ltl import Formula, Vocabulary
from ltl_torchrl.ltl.mining import mine
from ltl_torchrl.ltl.tokens import PAD
from ltl_torchrl.models.compose import composed, recombine
from ltl_torchrl.models.describer import Describer
from ltl_torchrl.models.lexicon import Lexicon
from ltl_torchrl.models.parser import Parser
from ltl_torchrl.train.parser.config import Config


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


def named_pools(rewards: FormulaRewards, cfg: Config, named_sets: Sequence[Sequence[str]]
                ) -> list[list[Formula]]:
    """Per command, the smallest mined formulas (``ltl.mine``) over the atoms its words name
    (``named_sets[c]``, from ``atom_names``) that use all of them: ``weak.mine`` of them, or
    ``weak.rerank_pool`` when the parser reranks them (:func:`rerank_round`)."""
    w = cfg.weak
    limit = max(w.mine, w.rerank_pool if w.rerank else 0)
    return [mine(traces, atoms, cover=True, limit=limit, **mine_options(cfg)) if atoms else []
            for traces, atoms in zip(rewards.traces, named_sets, strict=True)]


def mine_options(cfg: Config) -> dict:
    """The hypothesis space of ``ltl.mine`` that ``weak.*`` sets."""
    return dict(max_terms=cfg.weak.mine_terms, max_size=cfg.model.max_len,
                constructions=cfg.weak.mine_constructions)


def mine_round(memory: PseudoGold, rewards: FormulaRewards, cfg: Config,
               pools: Sequence[Sequence[Formula]], rank=None) -> dict[str, float]:
    """Offer every command's ``weak.mine`` smallest mined formulas (``ltl.mine``: first
    satisfied at the end of each of its demonstrations) to the memory, rewarded; first, the
    ``weak.mine`` smallest over its named atoms (``pools[c]``, :func:`named_pools`; a full
    memory admits a tie in reward first come, first kept). Counts for the logs."""
    cs: list[int] = []
    fs: list[Formula] = []
    for c, traces in enumerate(rewards.traces):
        found = list(pools[c][: cfg.weak.mine])
        found += [f for f in mine(traces, limit=cfg.weak.mine, **mine_options(cfg))
                  if f not in found]
        cs += [c] * len(found)
        fs += found
    print(f"mining: {len(fs)} formulas for {len(rewards.traces)} commands, scoring them",
          flush=True)
    added = memory.update(cs, fs, rewards(cs, fs), rank) if fs else 0
    return {"mined": float(len(fs)), "mine_added": float(added)}


@torch.no_grad()
def rerank_round(memory: PseudoGold, rewards: FormulaRewards, parser: Parser,
                 tokens: torch.Tensor, lengths: torch.Tensor,
                 pools: Sequence[Sequence[Formula]], k: int, rank=None, chunk: int = 4096
                 ) -> dict[str, float]:
    """Offer each command the ``k`` formulas of its mined pool (:func:`named_pools`) that the
    parser finds likeliest, ``log p(z | x)``, among those not in its memory, rewarded: the
    parser reads a long command the way it learned to read the short ones, and the pool holds
    only formulas the demonstrations end at (docs/spec.md §5.6 "Parser-ranked mining"). A
    formula that ties a kept one's reward replaces it when the rank scores it higher. Counts
    for the logs."""
    pairs = [(c, f) for c, pool in enumerate(pools) for f in pool
             if f not in memory.memory.get(c, {})]
    if not pairs:
        return {"reranked": 0.0, "rerank_added": 0.0}
    cs, fs = (list(x) for x in zip(*pairs, strict=True))
    was = parser.training
    parser.eval()
    try:
        enc = parser.encode(tokens[:, : int(lengths.max())].to(parser.device),
                            lengths.to(parser.device))
        targets = torch.as_tensor(parser.formulas.encode_batch(fs, parser.config.max_len + 1),
                                  device=parser.device)
        logp = parser.score(enc, torch.tensor(cs, device=parser.device), targets, chunk).cpu()
    finally:
        parser.train(was)
    best: dict[int, list[tuple[float, int]]] = {}
    for i, (c, lp) in enumerate(zip(cs, logp.tolist(), strict=True)):
        best.setdefault(c, []).append((-lp, i))
    pick = sorted(i for rows in best.values() for _, i in sorted(rows)[:k])
    cs, fs = [cs[i] for i in pick], [fs[i] for i in pick]
    added = memory.update(cs, fs, rewards(cs, fs), rank, ties=True)
    return {"reranked": float(len(fs)), "rerank_added": float(added)}


def composed_commands(sentences: Sequence[str], cfg: Config) -> list[int]:
    """The long commands, which :func:`compose_round` composes and :func:`recombined` does not
    join: ``weak.compose_from`` connectives or more."""
    w = cfg.weak
    return [c for c, s in enumerate(sentences)
            if sum(x in w.connectives for x in tokenize(s)) >= w.compose_from]


def recombined(memory: PseudoGold, sentences: Sequence[str], cfg: Config,
               generator: torch.Generator, long: Set[int]) -> list[tuple[str, Formula]]:
    """``weak.recombine`` new pseudo-gold pairs joined from two remembered commands not in
    ``long`` (:func:`composed_commands`), each read as its best formula
    (``models.compose.recombine``, docs/spec.md §5.8 "Recombination"): the parser reads a long
    command as the short ones it is made of, from pairs whose structure is right by
    construction. No new sentence is a training one or longer than the longest."""
    pairs = [(sentences[c], memory.formulas(c, 1)[0][0]) for c in sorted(memory.memory)
             if c not in long]
    return recombine(pairs, cfg.weak.recombine, generator,
                     max_words=max(len(tokenize(s)) for s in sentences),
                     max_size=cfg.model.max_len, avoid=set(sentences))


def compose_round(memory: PseudoGold, rewards: FormulaRewards, parser: Parser,
                  sentences: Sequence[str], cfg: Config, rank=None,
                  joined: set[tuple[int, Formula]] | None = None) -> dict[str, float]:
    """Offer each command with ``weak.compose_from`` connectives or more the formulas its
    clauses compose to (``models.compose``: cut at one or two ``weak.connectives``, each part
    read by the parser, ``weak.compose`` readings each, joined by ``&`` or ``|``) that its
    memory does not hold, rewarded: the parser reads a long command as the short ones it is
    made of (docs/spec.md §5.8 "Clause composition"). A formula that ties a kept one's reward
    replaces it when the rank scores it higher. The offered pairs are added to ``joined``.
    Counts for the logs."""
    w = cfg.weak
    which = composed_commands(sentences, cfg)
    cs: list[int] = []
    fs: list[Formula] = []
    found = composed(parser, [sentences[c] for c in which], w.connectives, w.compose,
                     max_size=cfg.model.max_len)
    for c, joins in zip(which, found, strict=True):
        new = [f for f in joins if f not in memory.memory.get(c, {})]
        cs += [c] * len(new)
        fs += new
    if joined is not None:
        joined.update(zip(cs, fs, strict=True))
    added = memory.update(cs, fs, rewards(cs, fs), rank, ties=True) if fs else 0
    return {"composed": float(len(fs)), "compose_added": float(added)}


def beam_round(memory: PseudoGold, rewards: FormulaRewards, parser: Parser,
               sentences: Sequence[str], width: int, rank=None) -> dict[str, float]:
    """Offer the ``width`` formulas of the parser's beam over every command to the memory,
    rewarded: what the parser learned from the commands it reads well, proposed for the long
    ones that sampling and mining rarely reach (docs/spec.md §5.6); a formula that ties the
    reward of one the memory holds replaces it when the rank scores it higher. Counts for the
    logs."""
    cs, fs = [], []
    for c, nbest in enumerate(parser.nbest(sentences, width=width, named=False)):
        cs += [c] * len(nbest)
        fs += [f for f, _ in nbest]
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


def fit_lexicon(lexicon: Lexicon, memory: PseudoGold, words: Sequence[Sequence[int]],
                skip: Set[tuple[int, Formula]] = frozenset()) -> None:
    """EM of ``lexicon`` on the memory: each remembered command means one of the formulas that
    tie its best reward (``PseudoGold.tied``) but the ``(command, formula)`` pairs in ``skip``
    (a command left with none is left out); words shared across commands decide which."""
    commands, tied = [], []
    for c in sorted(memory.memory):
        fs = [f for f in memory.tied(c) if (c, f) not in skip]
        if fs:
            commands.append(c)
            tied.append(fs)
    lexicon.fit([words[c] for c in commands], tied)
