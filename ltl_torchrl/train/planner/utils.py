"""Factories of planner training: formulas, env, model, held-out sets and greedy evaluation.

The ``utils_<domain>.py`` of TorchRL's sota-implementations: everything the training loop
(:mod:`ltl_torchrl.train.planner.pretrain`) builds, so that the loop reads like the algorithm. The
evaluation episodes it shares with the evaluation CLI (``EvalItem``, ``draw_feasible_maps``,
``run_episodes``, ``success_table``, ``uniform_policy``, ``write_items``) live in
:mod:`ltl_torchrl.models.planner_episodes` and are re-exported here.

Held-out partition. A formula is *held out* when the SHA-256 of its canonical (ungrounded) text
falls in the first ``heldout_fraction`` of the hash range (:func:`is_heldout`). The training
sampler (:class:`TrainingFormulas`) rejects held-out formulas, so the evaluation sets
(:func:`make_heldout_sets`), which keep only held-out formulas, contain no formula that
training ever sampled. The partition depends on nothing but the text, so it is the same in
every process and every run.

Evaluation sets. One per class of ``ltl.CLASSES`` (class samplers, at most ``class_max_size``
symbols) and one of general formulas (``ltl.sample_general``, at most ``general_max_size``
symbols), distinct formulas each on a fresh map drawn by the docs/spec.md §2.5 rules. A
(formula, map) pair is kept only if the BFS oracle (:mod:`ltl_torchrl.data.oracle`) finds a
demonstration within the horizon and the formula is not already satisfied at step 0: the
oracle's success is 100% by construction, and every failure of the planner is its own.
"""

from __future__ import annotations

import dataclasses
import functools
import hashlib
import random
from collections.abc import Sequence
from dataclasses import dataclass

import torch
from tensordict import NonTensorStack, TensorDict
from torch import Tensor
from torchrl.envs import Compose, InitTracker, TransformedEnv
from tqdm import tqdm

from ltl_torchrl.data.belief import belief_actions
from ltl_torchrl.data.oracle import optimal_actions
from ltl_torchrl.data.product import TransitionCache
from ltl_torchrl.envs import world as W
from ltl_torchrl.envs.actions import pad_actions
from ltl_torchrl.envs.formula_tensors import FORMULA_KEY, FormulaTrees, tree_tensors
from ltl_torchrl.envs.maps import Map, maps_to_layout
from ltl_torchrl.envs.task import CraftTaskEnv
from ltl_torchrl.envs.task_list import TaskListEnv
from ltl_torchrl.envs.transforms import RewardShaping
from ltl_torchrl.ltl import (
    CLASSES,
    CONSTRUCTIONS,
    Formula,
    ground,
    parse,
    sample_construction,
    sample_formula,
    sample_general,
)
from ltl_torchrl.models.planner import CompositionalPlanner
from ltl_torchrl.models.planner_arch import PlannerConfig
from ltl_torchrl.models.planner_episodes import (  # re-exported: the training loop's evaluation
    EVAL_SETS,  # noqa: F401
    GENERAL,
    EvalItem,
    draw_feasible_maps,
    run_episodes,  # noqa: F401
    success_table,  # noqa: F401
    uniform_policy,  # noqa: F401
    write_items,  # noqa: F401
)
from ltl_torchrl.models.planner_modules import (
    PlannerActorCritic,
    PlannerTrunk,
    make_planner_actor_critic,
)


@dataclass
class EnvConfig:
    """The ``env`` config group: the training distribution and the batched task env."""

    n_envs: int = 128  # parallel worlds per env (per worker)
    max_nodes: int = 48  # M: node padding of the grounded formula trees
    class_max_size: int = 16  # symbols of an ungrounded class formula
    general_max_size: int = 10  # symbols of an ungrounded general formula
    p_general: float = 0.3  # probability that a training formula is general
    class_weights: dict[str, float] | None = None  # default: uniform over ltl.CLASSES; may
    #                                                also weigh ltl.CONSTRUCTIONS
    formulas: list[str] | None = None  # a fixed training set instead (tiny runs, tests)
    heldout_fraction: float = 0.1
    feasible_only: bool = True  # keep formulas the oracle satisfies on some random map
    feasible_maps: int = 2  # random maps tried per formula by that check
    max_formulas: int = 8192  # CraftTaskEnv registry bound (then it redraws seen formulas)
    horizon: int = W.HORIZON
    shaping: float = 0.0  # potential-based reward shaping coefficient (RewardShaping); 0 = off
    shaping_world: bool = True  # the potential includes the distance to the next object
    shaping_form: str = "linear"  # "linear" (-c * to-go) or "value" (c * gamma ** to-go)
    shaping_gamma: float | None = None  # discount of the shaping; None: the learner's loss.gamma


# ------------------------------------------------------------------------------ formulas
def formula_hash(formula: Formula | str) -> float:
    """A number in ``[0, 1)`` from the SHA-256 of the canonical text of ``formula``."""
    digest = hashlib.sha256(str(formula).encode("utf-8")).digest()
    return int.from_bytes(digest[:8], "big") / 2.0**64


def is_heldout(formula: Formula | str, fraction: float) -> bool:
    """Whether ``formula`` is in the held-out partition (never sampled for training)."""
    return formula_hash(formula) < fraction


def grounded_size(formula: Formula) -> int:
    """Nodes of the grounded tree: each base atom ``p`` becomes ``closer_p U p`` (+2)."""
    return ground(formula).size


class TrainingFormulas:
    """The training sampler: ``sampler(rng) -> Formula`` for :class:`CraftTaskEnv`.

    With probability ``p_general`` a general formula of at most ``general_max_size`` symbols,
    else a formula of a class drawn by ``class_weights``, of at most ``class_max_size``
    symbols (or of a construction, ``sequence`` or ``until``, when the weights name one).
    Formulas in the held-out partition, or whose grounded tree exceeds ``max_nodes``, are
    rejected and redrawn. With ``feasible_only``, formulas are drawn ``pool`` at a time and
    only those the oracle can satisfy on at least one of ``feasible_maps`` random maps are
    kept (``G tree``, ``apple U G flag``, ... would only teach that every episode fails). A
    picklable object (collector workers are spawned).
    """

    def __init__(self, cfg: EnvConfig):
        self.p_general = cfg.p_general
        self.class_max_size = cfg.class_max_size
        self.general_max_size = cfg.general_max_size
        self.heldout_fraction = cfg.heldout_fraction
        self.max_nodes = cfg.max_nodes
        self.feasible_only = cfg.feasible_only
        self.feasible_maps = cfg.feasible_maps
        self.pool = 256
        self.horizon = cfg.horizon
        weights = cfg.class_weights or {c: 1.0 for c in CLASSES}
        unknown = set(weights) - set(CLASSES) - set(CONSTRUCTIONS)
        if unknown:
            raise ValueError(f"env.class_weights: unknown classes {sorted(unknown)}")
        self.classes = [c for c in (*CLASSES, *CONSTRUCTIONS) if weights.get(c, 0) > 0]
        self.weights = [weights[c] for c in self.classes]
        self._queue: list[Formula] = []

    def draw(self, rng: random.Random) -> Formula:
        """One formula of the training distribution, held-out ones included."""
        if not self.classes or rng.random() < self.p_general:
            return sample_general(rng, self.general_max_size)
        cls = rng.choices(self.classes, self.weights)[0]
        if cls in CONSTRUCTIONS:
            return sample_construction(cls, rng)
        return sample_formula(cls, rng, max_size=self.class_max_size)

    def allowed(self, rng: random.Random) -> Formula:
        """One formula outside the held-out partition that fits ``max_nodes``."""
        for _ in range(1000):
            f = self.draw(rng)
            if not is_heldout(f, self.heldout_fraction) and grounded_size(f) <= self.max_nodes:
                return f
        raise RuntimeError("TrainingFormulas: 1000 rejections in a row; check env config")

    def __call__(self, rng: random.Random) -> Formula:
        if not self.feasible_only:
            return self.allowed(rng)
        for _ in range(100):
            if self._queue:
                return self._queue.pop()
            batch = [self.allowed(rng) for _ in range(self.pool)]
            gen = torch.Generator().manual_seed(rng.getrandbits(62))
            found = draw_feasible_maps(batch, gen, self.feasible_maps, self.horizon)
            self._queue = [f for f, hit in zip(batch, found, strict=True) if hit is not None]
            self._queue.reverse()
        raise RuntimeError("TrainingFormulas: no feasible formula in 100 pools")


# ------------------------------------------------------------------------------ env, model
def make_env(cfg: EnvConfig, planner: PlannerConfig, seed: int | None = None,
             tasks: TaskListEnv | None = None) -> TransformedEnv:
    """The training env: ``CraftTaskEnv`` (or the given ``tasks`` env, which replays stored
    tasks) + ``RewardShaping`` (when ``cfg.shaping``) + ``InitTracker`` + ``FormulaTrees`` +
    state primer.

    A top-level function: ``functools.partial(make_env, cfg, planner)`` is the picklable env
    factory that collectors (and their spawned workers) call.
    """
    base = tasks
    if base is None:
        source = ({"formulas": [parse(f) for f in cfg.formulas]} if cfg.formulas
                  else {"sampler": TrainingFormulas(cfg)})
        base = CraftTaskEnv(**source, batch_size=[cfg.n_envs], horizon=cfg.horizon,
                            max_formulas=cfg.max_formulas, seed=seed,
                            memory=planner.memory_hidden > 0)
    shaping = [RewardShaping(
        cfg.shaping,
        gamma=0.9 if cfg.shaping_gamma is None else cfg.shaping_gamma,
        world=cfg.shaping_world,
        form=cfg.shaping_form,
    )] if cfg.shaping else []
    primer = PlannerTrunk(CompositionalPlanner(planner), cfg.max_nodes).make_tensordict_primer()
    return TransformedEnv(
        base, Compose(*shaping, InitTracker(), FormulaTrees(cfg.max_nodes), primer))


def env_factory(cfg: EnvConfig, planner: PlannerConfig) -> functools.partial:
    """``make_env`` bound to the configs (picklable)."""
    return functools.partial(make_env, cfg, planner)


def make_actor_critic(planner: PlannerConfig, max_nodes: int) -> PlannerActorCritic:
    """A fresh planner network wrapped as a TorchRL actor-critic."""
    return make_planner_actor_critic(CompositionalPlanner(planner), max_nodes=max_nodes)


# ------------------------------------------------------------------------------ demonstrations
def make_demos(cfg: EnvConfig, n: int, seed: int, candidates: int = 2,
               progress: bool = False) -> TensorDict:
    """``n`` oracle demonstrations for :class:`~ltl_torchrl.losses.imitation.PlannerImitation`:
    formulas of the training sampler (never held-out ones), each on a fresh map on which the
    oracle satisfies it (one of ``candidates`` tried; formulas none of them makes feasible are
    skipped), deterministic given ``seed``. A TensorDict ``[n]``: ``grid``, ``agent``,
    ``facing``, ``action [n, horizon]`` (zero-padded), ``length``, the labels of
    :class:`~ltl_torchrl.losses.imitation.PlannerImitation` (``optimal``: the action taken,
    ``distance``: the steps left), the ``"formula"`` trees and ``formula_text`` (grounded).
    With ``cfg.formulas`` set, the formulas are drawn from those, as the env does."""
    rng, gen = random.Random(seed), torch.Generator().manual_seed(seed)
    if cfg.formulas:  # the env's fixed formulas, as make_env
        fixed = [parse(f) for f in cfg.formulas]
        sampler = lambda r: r.choice(fixed)  # noqa: E731
    else:
        sampler = TrainingFormulas(dataclasses.replace(cfg, feasible_only=False))
    formulas: list[Formula] = []
    maps: list[Map] = []
    actions: list[tuple[str, ...]] = []
    with tqdm(total=n, desc="oracle demos", unit="demo", disable=None if progress else True) as bar:
        while len(formulas) < n:
            batch = [sampler(rng) for _ in range(min(1000, 2 * (n - len(formulas)) + 8))]
            for f, hit in zip(batch, draw_feasible_maps(batch, gen, candidates, cfg.horizon),
                              strict=True):
                if hit is not None and len(formulas) < n:
                    formulas.append(ground(f))
                    maps.append(hit[0])
                    actions.append(hit[1])
                    bar.update()
    grid, agent, facing = maps_to_layout(maps)
    padded = pad_actions(actions, cfg.horizon)
    length = torch.tensor([len(a) for a in actions], dtype=torch.int64)
    distance = (length.unsqueeze(-1) - torch.arange(cfg.horizon)).clamp(min=0)
    return TensorDict({
        "grid": grid, "agent": agent, "facing": facing, "action": padded, "length": length,
        "optimal": torch.nn.functional.one_hot(padded, len(W.ACTIONS)).bool()
                   & (distance > 0).unsqueeze(-1),
        "distance": distance,
        FORMULA_KEY: tree_tensors(formulas, cfg.max_nodes)[FORMULA_KEY],
        "formula_text": NonTensorStack(*map(str, formulas)),
    }, [n])


def expert_labels(rows: TensorDict, formulas: Sequence[Formula], expert: str = "oracle",
                  samples: int = 8, seed: int = 0, cache: TransitionCache | None = None,
                  horizon: int = W.HORIZON, position: bool = False) -> tuple[Tensor, Tensor]:
    """``(optimal, distance)`` along the ``action``/``length`` trajectories of ``rows`` (in
    the format of :func:`make_demos`, grounded ``formulas``) by the ``expert``: ``oracle``
    (:func:`ltl_torchrl.data.oracle.optimal_actions`, which sees the whole map) or ``belief``
    (:func:`ltl_torchrl.data.belief.belief_actions` over ``samples`` maps, which knows only
    the cells seen so far, and where the robot stands if ``position``): every action it
    labels at every state."""
    layout = tuple(rows[k] for k in ("grid", "agent", "facing"))
    if expert == "belief":
        return belief_actions(formulas, layout, rows["action"], rows["length"], samples, seed,
                              cache, horizon, position)
    return optimal_actions(formulas, layout, rows["action"], rows["length"], horizon,
                           cache=cache)


# ------------------------------------------------------------------------------ eval sets
def make_heldout_sets(
    env: EnvConfig, per_class: int, general: int, seed: int, max_rounds: int = 10,
    candidates: int = 4, constructions: int = 0,
) -> list[EvalItem]:
    """The held-out evaluation sets (module doc): ``per_class`` items of each class,
    ``general`` items of general formulas and ``constructions`` of each of
    ``ltl.CONSTRUCTIONS`` (after the others and in that order, so that the earlier sets do not
    depend on it), deterministic given ``seed``.

    A set whose first round finds no feasible (formula, map) pair is left empty: ``safety``
    (``G P``, ``P`` propositional) always is, since the one-step trace already satisfies or
    violates ``G P``, so no episode under it exists.
    """
    rng = random.Random(seed)
    gen = torch.Generator().manual_seed(seed)
    wanted = {c: per_class for c in CLASSES} | {GENERAL: general}
    wanted |= {c: constructions for c in CONSTRUCTIONS if constructions}
    items: list[EvalItem] = []
    for name, count in wanted.items():
        seen: set[Formula] = set()
        kept: list[EvalItem] = []
        for _ in range(max_rounds):
            need = count - len(kept)
            if need <= 0:
                break
            batch: list[Formula] = []
            for _ in range(200 * need):
                if len(batch) >= need + need // 2 + 2:
                    break
                if name == GENERAL:
                    f = sample_general(rng, env.general_max_size)
                elif name in CONSTRUCTIONS:
                    f = sample_construction(name, rng)
                else:
                    f = sample_formula(name, rng, max_size=env.class_max_size)
                if (f not in seen and is_heldout(f, env.heldout_fraction)
                        and grounded_size(f) <= env.max_nodes):
                    seen.add(f)
                    batch.append(f)
            found = draw_feasible_maps(batch, gen, candidates, env.horizon)
            for f, hit in zip(batch, found, strict=True):
                if hit is not None and len(kept) < count:
                    kept.append(EvalItem(str(f), name, hit[0], hit[1]))
            if not kept:
                break
        items += kept
    return items
