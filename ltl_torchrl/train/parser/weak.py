"""Weak supervision of the parser (docs/spec.md §5, paper §5): ``method=reinforce | iml``.

The parser learns from (command, demonstrations) pairs and the pretrained planner only:
training commands are loaded and their ``formula``/``class`` fields dropped before anything
else sees them. One collector (``collectors.make_collector``) runs the parser's
``ProbabilisticActor`` on :class:`~ltl_torchrl.envs.parse_env.ParseEnv` batches of
``B`` commands × ``K`` sampled formulas, rewarded by ``R(z, E)``
(:class:`~ltl_torchrl.envs.parse_env.FormulaRewards` with the planner's
:class:`~ltl_torchrl.models.reward.PlannerScorer`: acceptance of every demonstration, then
the planner's mean likelihood of the demonstrated actions; cached per (command, formula)).
On worker processes (``collector.kind`` other than ``single``) each worker builds its env
over its share of the commands (:func:`~ltl_torchrl.train.parser.workers.parse_envs`); the
weights and the sampling schedule (:class:`~ltl_torchrl.models.sampling.ScheduledActor`)
reach it after every update.

- ``reinforce``: each batch is one step of ``J_RL + α J_GEN``
  (:class:`~ltl_torchrl.losses.reinforce.ParserReinforce`);
- ``iml``: an epoch is one exploration round (every command once, ``K`` samples) that feeds
  the per-command pseudo-gold memory (:class:`~ltl_torchrl.losses.iml.PseudoGold`), then
  ``fit_passes`` passes of weighted maximum likelihood on it (``J_IML + α J_GEN``). With
  ``weak.describe`` λ > 0 the memory ranks accepted formulas by ``log R + λ log p(x | z)``,
  ``p(x | z)`` from a :class:`~ltl_torchrl.models.describer.Describer` fitted to the memory
  before each fit (a generative ranker: formulas that leave out what the command says rank
  lower), and keeps ``weak.memory_keep`` of them for re-ranking. With ``weak.edits`` k > 0,
  a local search follows (:func:`~ltl_torchrl.losses.iml.edit_round`): the k accepted
  one-edit neighbours of each command's best formula (``weak.wraps``: also those with one more
  temporal operator) that the reward's cheap factors and the describer (when on) rank first
  are rewarded and offered to the memory. With ``weak.mine`` m > 0, the memory starts from
  the m smallest formulas of a normal-form hypothesis space that each command's
  demonstrations first satisfy at their last step (:func:`~ltl_torchrl.ltl.mining.mine`;
  specification mining from the traces alone), rewarded before the first fit. With
  ``weak.lexicon`` λ > 0 a word-alignment :class:`~ltl_torchrl.models.lexicon.Lexicon` is
  fitted by EM to each command's tied best formulas before each fit (and when a run
  resumes), and orders the memory by ``log R + λ log p(x | z)``; the memory then keeps
  formulas by ``R`` alone (``train.parser.memory``). With ``weak.named_atoms`` the atom each
  word names is learned first from where the training demonstrations go
  (:func:`~ltl_torchrl.models.lexicon.atom_names`): mining offers formulas over all of a
  command's named atoms first, and the exported parser keeps the names, so its beam returns
  first the formulas that name them all (``Parser.named_first``). With ``weak.beam`` k > 0,
  from the second epoch on the parser's k-beam over every command joins the memory, rewarded.
With ``weak.recombine`` n > 0, each fit also trains on n commands joined from two remembered
short ones ("A and B" -> ``(z_A) & (z_B)``, :func:`~ltl_torchrl.train.parser.memory.recombined`).

Schedules per epoch: the curriculum on the sampling budget (``budget_start`` tokens, +
``budget_step`` every ``budget_every`` epochs), ε from ``epsilon`` to ``epsilon_final``, α
warm-up. Selection: validation Exec of greedy parses, ties broken by their validation reward
— no formula is needed (validation Exact is logged when the file has formulas).
Every ``logger.video_interval`` epochs the dashboards get the planner's rendered execution of
the greedy parses of two validation commands (``val/exec/<i>``).
"""

from __future__ import annotations

import dataclasses
import functools
import math
import pickle
import time
import warnings
from collections.abc import Sequence

import torch
from tensordict import TensorDict

from ltl_torchrl.collectors import make_collector
from ltl_torchrl.data import Command
from ltl_torchrl.data.demonstrators import MaxEntScorer, RationalScorer
from ltl_torchrl.data.grammar import tokenize
from ltl_torchrl.envs.parse_env import FormulaRewards, ParseEnv
from ltl_torchrl.losses import SupervisedLoss
from ltl_torchrl.losses.iml import DescriberLoss, PseudoGold, edit_round
from ltl_torchrl.losses.reinforce import ParserReinforce
from ltl_torchrl.ltl import Formula, neighbours, parse
from ltl_torchrl.ltl.mining import touched_atoms
from ltl_torchrl.models import (
    CompositionalPlanner,
    Parser,
    WordVocab,
    load_planner,
    make_parser_actor,
)
from ltl_torchrl.models.describer import Describer
from ltl_torchrl.models.lexicon import Lexicon, atom_names, named
from ltl_torchrl.models.reward import PlannerScorer
from ltl_torchrl.models.sampling import ScheduledActor
from ltl_torchrl.train.checkpoint import CheckpointError
from ltl_torchrl.train.common import ConfigError, repo_path, require_file
from ltl_torchrl.train.loggers import log_executions
from ltl_torchrl.train.parser.checks import check
from ltl_torchrl.train.parser.config import Config, WeakConfig, load_splits
from ltl_torchrl.train.parser.loop import (
    fit_epochs,
    minibatch_epoch,
    optimizer_step,
    parser_val_metrics,
    trim_padding,
)
from ltl_torchrl.train.parser.memory import (
    beam_round,
    compose_round,
    composed_commands,
    describer_prior,
    fit_lexicon,
    lexicon_prior,
    mine_round,
    named_pools,
    prior_rank,
    recombined,
    rerank_round,
)
from ltl_torchrl.train.parser.workers import collector_workers, parse_envs
from ltl_torchrl.train.progress import bar

VIDEO_COMMANDS = 2  # validation commands whose execution is logged (logger.video_interval)


def without_formulas(commands: Sequence[Command]) -> list[Command]:
    """The commands with ``formula`` and ``class`` removed: what weak supervision may read."""
    return [dataclasses.replace(c, formula=None, cls=None) for c in commands]


def schedule(cfg: Config, epoch: int) -> dict[str, float]:
    """ε, the sampling budget and α at ``epoch`` (0-based)."""
    w, last = cfg.weak, max(cfg.optim.epochs - 1, 1)
    eps = w.epsilon + (w.epsilon_final - w.epsilon) * min(epoch / last, 1.0)
    budget = min(w.budget_start + w.budget_step * (epoch // w.budget_every), cfg.model.max_len)
    alpha = cfg.loss.gen_coeff * (min(1.0, (epoch + 1) / w.gen_warmup) if w.gen_warmup else 1.0)
    return {"epsilon": eps, "budget": budget, "gen_coeff": alpha}


def reward_planner(cfg: Config) -> CompositionalPlanner | None:
    """The planner of ``R(z, E)`` (``weak.planner``), or ``None`` with ``weak.reward=accept``."""
    if cfg.weak.reward != "planner":
        return None
    path = require_file(repo_path(cfg.weak.planner), "weak.planner checkpoint")
    try:
        return load_planner(path)
    except (CheckpointError, ValueError, KeyError, RuntimeError, EOFError,
            pickle.UnpicklingError) as err:
        reason = str(err).splitlines()[0] if str(err) else type(err).__name__
        raise ConfigError(f"weak.planner {path} is not a planner checkpoint: {reason}") from None


def make_rewards(commands: Sequence[Command], planner: CompositionalPlanner | None,
                 w: WeakConfig) -> FormulaRewards:
    """``R(z, E)`` for ``commands`` (cached): acceptance, then the demonstrator model of
    ``w.reward`` — the planner's likelihood (``planner``), the rational or maximum-entropy
    demonstrator's (``data.demonstrators``), or acceptance alone (``accept``) — times
    ``w.early_factor`` and ``w.size_decay`` (class doc of ``FormulaRewards``)."""
    demos = [c.demos for c in commands]
    try:
        scorer = {"planner": lambda: PlannerScorer(planner, demos),
                  "rational": lambda: RationalScorer(demos, epsilon=w.demo_epsilon),
                  "maxent": lambda: MaxEntScorer(demos, epsilon=w.demo_epsilon,
                                                 slack=w.maxent_slack),
                  "accept": lambda: None}[w.reward]()
        return FormulaRewards([[d.trace for d in c.demos] for c in commands], scorer,
                              early_factor=w.early_factor, size_decay=w.size_decay)
    except ValueError as err:  # the scorers and FormulaRewards check their ranges
        raise ConfigError(f"weak.{err}") from None


def show_executions(parser: Parser, planner: CompositionalPlanner, commands: Sequence[Command]):
    """``show(logger, step)`` for ``fit_epochs``: the planner's execution of the parser's greedy
    parse of the first ``VIDEO_COMMANDS`` commands, each on its first demonstration's map."""
    shown = list(commands[:VIDEO_COMMANDS])
    sentences, maps = [c.sentence for c in shown], [c.demos[0].map for c in shown]
    return lambda logger, step: log_executions(
        logger, planner, parser.parse(sentences, mode="greedy"), maps, step, tag="val/exec")


class _State:
    """Resumable extra state: the pseudo-gold memory, the learned baseline, the describer, the
    env's command stream, the pairs clause composition offered; loading it resets the
    collector, which draws the batch it held."""

    def __init__(self, env: ParseEnv, memory: PseudoGold | None, loss: ParserReinforce | None,
                 describer: Describer | None, collector=None,
                 joined: set[tuple[int, Formula]] | None = None):
        self.env, self.memory, self.loss, self.describer = env, memory, loss, describer
        self.collector, self.joined = collector, joined if joined is not None else set()

    def state_dict(self) -> dict:
        return {"memory": self.memory.state_dict() if self.memory else None,
                "baseline": self.loss.critic.state_dict() if self.loss else None,
                "describer": self.describer.state_dict() if self.describer else None,
                "env": self.env.state_dict(),
                "joined": sorted((c, str(f)) for c, f in self.joined)}

    def load_state_dict(self, state: dict) -> None:
        if self.memory is not None and state.get("memory"):
            self.memory.load_state_dict(state["memory"])
        if self.loss is not None and state.get("baseline"):
            self.loss.critic.load_state_dict(state["baseline"])
        if self.describer is not None and state.get("describer"):
            self.describer.load_state_dict(state["describer"])
        self.env.load_state_dict(state["env"])
        self.joined.clear()
        self.joined.update((int(c), parse(f)) for c, f in state.get("joined", []))
        if self.collector is not None:  # in-process: draw the held batch again
            self.collector.reset()


def train(cfg: Config) -> dict:
    """Weak supervision, ``cfg.method`` ∈ {reinforce, iml} (module docstring)."""
    check(cfg)
    train_cmds, val = load_splits(cfg, need_formula=False)
    train_cmds = without_formulas(train_cmds)
    if len(train_cmds) < collector_workers(cfg):
        raise ConfigError(f"{len(train_cmds)} training commands for "
                          f"collector.num_workers={collector_workers(cfg)}: each needs one")
    w = cfg.weak
    parser = Parser(WordVocab.build(c.sentence for c in train_cmds), cfg.model)
    print(parser.init_embeddings())
    planner = reward_planner(cfg)
    rewards, val_rewards = make_rewards(train_cmds, planner, w), make_rewards(val, planner, w)
    words = [tokenize(c.sentence) for c in train_cmds]
    if w.named_atoms:  # exported with the parser: its beam puts formulas that name them first
        parser.atom_names = atom_names(words, [touched_atoms(t) for t in rewards.traces])
        print(f"atom names: {len(parser.atom_names)} words name an atom", flush=True)
    named_sets = [named(x, parser.atom_names) for x in words]  # empty without names
    sentences = [c.sentence for c in train_cmds]
    tokens, lengths = (t.cpu() for t in parser.tokenize(sentences))
    ids = [t[:n].tolist() for t, n in zip(tokens, lengths.tolist(), strict=True)]
    env = ParseEnv(ids, rewards, vocab=parser.formulas, max_len=cfg.model.max_len,
                   batch_size=[w.commands, w.samples], seed=cfg.seed)  # workers: decodes only
    actor = make_parser_actor(parser, cfg.model.max_len, return_log_prob=False)
    sampler = ScheduledActor(actor, w.epsilon, w.budget_start)
    with warnings.catch_warnings():  # the parser needs no InitTracker (no recurrent state)
        warnings.filterwarnings("ignore", message="The env passed to Collector is missing")
        collector = make_collector(dataclasses.replace(
            cfg.collector, total_frames=-1, frames_per_batch=w.commands * w.samples),
            parse_envs(cfg, env, ids, rewards), sampler)
    batches = iter(collector)

    def sync() -> None:
        """Send the new weights and schedule to the workers (in-process: nothing to send)."""
        if cfg.collector.kind != "single":
            collector.update_policy_weights_()
    per_round = math.ceil(len(train_cmds) / w.commands)
    print(f"parser: {sum(p.numel() for p in parser.parameters()):,} parameters, "
          f"{len(parser.words)} words, {len(train_cmds)} train / {len(val)} val commands; "
          f"{cfg.method}: {w.commands} commands x {w.samples} formulas per batch, "
          f"{per_round} batches per epoch", flush=True)

    def explore(batch: TensorDict) -> dict[str, float]:
        reward = batch["next", "reward"]
        return {"reward": float(reward.mean()), "accepted": float((reward > 0).float().mean())}

    parser_params = list(parser.parameters())
    if cfg.method == "reinforce":
        loss = ParserReinforce(actor, parser, len(train_cmds), w.baseline, cfg.loss.gen_coeff)
        memory = None
        params = parser_params + list(loss.critic.parameters())
    else:
        loss, memory = None, PseudoGold(w.memory, w.memory_keep or w.memory,
                                        keep_by="reward" if w.lexicon else "score")
        iml_loss = SupervisedLoss(parser, cfg.loss.gen_coeff, max_len=cfg.model.max_len,
                                  marginal=w.weighting == "marginal")
        params = parser_params
    describer = rank = prior = None
    if w.describe > 0:
        describer = Describer(len(parser.formulas), len(parser.words))
        describe_loss, describe_params = DescriberLoss(describer), list(describer.parameters())
        prior = describer_prior(describer, parser.formulas, tokens, cfg.model.max_len)
        rank = prior_rank(prior, w.describe)
        params = params + describe_params
    lexicon = Lexicon() if w.lexicon > 0 else None
    if lexicon is not None:
        prior = lexicon_prior(lexicon, ids)
        rank = prior_rank(prior, w.lexicon)
    edit = functools.partial(neighbours, atoms=parser.formulas.atoms,
                             joins=[op for op in ("|", "&") if op in parser.formulas.index],
                             max_size=cfg.model.max_len, wraps=list(w.wraps))

    pools: list[list[Formula]] = []  # named_pools, mined when first needed (and on resume)
    joined: set[tuple[int, Formula]] = set()  # (command, formula) pairs composition offered:
    lexicon_skip = frozenset() if w.compose_lexicon else joined  # the lexicon skips them
    long_commands = frozenset(composed_commands(sentences, cfg))

    def train_epoch(epoch: int, optim) -> dict[str, float]:
        s = schedule(cfg, epoch)
        sampler.set_schedule(epsilon=s["epsilon"], budget=int(s["budget"]))
        sync()
        sums: dict[str, float] = {}
        if lexicon is not None and not lexicon.fitted:  # a resumed run has only the memory
            fit_lexicon(lexicon, memory, ids, lexicon_skip)

        def add(d: dict[str, float], n: int) -> None:
            for k, v in d.items():
                sums[k] = sums.get(k, 0.0) + v / n

        def fit(loss_fn, fit_params, joined_pairs=()) -> None:
            """``fit_passes`` passes of ``loss_fn`` over the memory's pseudo-gold rows (and the
            recombined ``joined_pairs``, without the long commands' rows unless
            ``weak.recombine_long``)."""
            x, n, extra, skip = tokens, lengths, [], frozenset()
            if joined_pairs:
                x, n = (t.cpu() for t in parser.tokenize(
                    sentences + [s for s, _ in joined_pairs]))
                extra = [(len(sentences) + i, f) for i, (_, f) in enumerate(joined_pairs)]
                skip = frozenset() if w.recombine_long else long_commands
            rb = memory.replay_buffer(x, n, parser.formulas, cfg.model.max_len,
                                      cfg.optim.batch_size, w.weighting, extra, skip)
            if rb is None:
                return
            steps = math.ceil(len(rb) / cfg.optim.batch_size)
            for _ in bar(range(w.fit_passes), f"epoch {epoch + 1}: fit", w.fit_passes, "pass"):
                add(minibatch_epoch(rb, steps, lambda b: loss_fn(trim_padding(b, target="target")),
                                    optim, fit_params, cfg.optim.grad_clip), w.fit_passes)

        t0 = time.monotonic()
        for _ in bar(range(per_round), f"epoch {epoch + 1}: explore", per_round, "batch"):
            batch = next(batches)
            batch = batch.reshape(-1, *batch.shape[-2:])  # workers: [W, B / W, K, 1] -> [B, K, 1]
            add(explore(batch), per_round)
            if loss is not None:
                if loss.gen is not None:
                    loss.gen.gen_coeff = s["gen_coeff"]
                add(optimizer_step(optim, params, loss(batch), cfg.optim.grad_clip), per_round)
                sync()
            else:
                commands = batch["command"].reshape(-1).tolist()
                memory.update(commands, env.formulas(batch["action"]),
                              batch["next", "reward"].reshape(-1), rank)
        sums["explore_s"] = time.monotonic() - t0
        if memory is not None:
            if describer is not None:  # fit p(x | z) to the memory, then rank it again
                t0 = time.monotonic()
                fit(describe_loss, describe_params)
                memory.rescore(rank)
                sums["describe_s"] = time.monotonic() - t0
            if w.mine and epoch == 0:  # before the first fit: the mined formulas
                t0 = time.monotonic()
                pools[:] = pools or named_pools(rewards, cfg, named_sets)
                add(mine_round(memory, rewards, cfg, pools, rank), 1)
                sums["mine_s"] = time.monotonic() - t0
            if w.rerank and epoch > 0:  # the fitted parser picks among the mined formulas
                t0 = time.monotonic()
                pools[:] = pools or named_pools(rewards, cfg, named_sets)
                add(rerank_round(memory, rewards, parser, tokens, lengths, pools, w.rerank,
                                 rank), 1)
                sums["rerank_s"] = time.monotonic() - t0
            if w.compose and epoch > 0:  # the fitted parser reads each command's clauses
                t0 = time.monotonic()
                add(compose_round(memory, rewards, parser, sentences, cfg, rank, joined), 1)
                sums["compose_s"] = time.monotonic() - t0
            if w.beam and epoch > 0:  # what the fitted parser reads into each command
                t0 = time.monotonic()
                add(beam_round(memory, rewards, parser, sentences, w.beam, rank), 1)
                sums["beam_s"] = time.monotonic() - t0
            if w.edits:
                t0 = time.monotonic()
                add(edit_round(memory, edit, rewards, prior, w.edits, rank), 1)
                sums["edit_s"] = time.monotonic() - t0
            if lexicon is not None:  # the words break the reward's ties
                t0 = time.monotonic()
                fit_lexicon(lexicon, memory, ids, lexicon_skip)
                memory.rescore(rank)
                sums["lexicon_s"] = time.monotonic() - t0
            pairs = []
            if w.recombine:  # long commands made of short ones, read as their memories
                pairs = recombined(memory, sentences, cfg,
                                   torch.Generator().manual_seed(cfg.seed * 7919 + epoch),
                                   long_commands)
                sums["recombined"] = float(len(pairs))
            t0 = time.monotonic()
            iml_loss.gen_coeff = s["gen_coeff"]
            fit(iml_loss, parser_params, pairs)
            sums["fit_s"] = time.monotonic() - t0
            add({"memory_coverage": memory.coverage(len(train_cmds)),
                 "memory_formulas": float(sum(len(v) for v in memory.memory.values()))}, 1)
        add({k: float(v) for k, v in s.items()}, 1)
        add({"reward_cache": float(len(rewards.cache))}, 1)
        return sums

    state = _State(env, memory, loss, describer,
                   collector if cfg.collector.kind == "single" else None, joined)
    try:
        return fit_epochs(cfg, parser, train_epoch,
                    lambda: parser_val_metrics(parser, val, rewards=val_rewards),
                    lambda m: (m["exec"], m["reward"])[:: 1 if w.select == "exec" else -1],
                    state=state, params=params,
                    show=None if planner is None else show_executions(parser, planner, val))
    finally:
        collector.shutdown()
