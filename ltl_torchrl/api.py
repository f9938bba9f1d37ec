"""The library in five minutes: a command into LTL_f (:class:`Parser`), a formula executed on a
map (:class:`Planner`).

Released checkpoints are found by name from any working directory (:func:`find_checkpoint`):
``Parser.load("supervised")`` is ``checkpoints/parser-supervised.pt`` of the source checkout
(or of ``$LTL_TORCHRL_CHECKPOINTS``), ``Planner.load()`` is ``checkpoints/planner.pt``. The
formulas shown are simplified (:func:`~ltl_torchrl.ltl.simplify`); ``decoded`` keeps the one
the model produced, which evaluation scores.

>>> from ltl_torchrl import Parser, Planner, random_map
>>> parser = Parser.load("supervised")
>>> result = parser.parse("eventually take the apple")
>>> str(result.formula), result.guess, len(result.nbest) > 1
('F apple', False, True)
>>> run = Planner.load().execute(result, random_map(result.formula, seed=0))
>>> run.success, run.steps == len(run.actions), run.frames[0].dtype
(True, True, dtype('uint8'))
>>> r = parser.parse("always be near the home")   # a word it never saw: read by GloVe
>>> str(r.formula), r.unseen_words, r.guess
('G house', ('home',), False)
>>> r = parser.parse("eventually take the zqxv")   # no meaning at all
>>> r.unknown_words, r.guess
(('zqxv',), True)
>>> r = parser.parse("do not go to the flag")   # this parser has no "!": it cannot say "not"
>>> str(r.formula), r.negation_unsupported
('G flag', True)
"""

from __future__ import annotations

import os
from collections.abc import Mapping, Sequence
from dataclasses import dataclass
from pathlib import Path
from typing import overload

import numpy as np
import torch

from ltl_torchrl.data.grammar import tokenize
from ltl_torchrl.data.oracle import solve_batch
from ltl_torchrl.envs import world as W
from ltl_torchrl.envs.layout import sample_layout
from ltl_torchrl.envs.maps import Map, layout_to_maps
from ltl_torchrl.envs.render import render_execution, save_gif
from ltl_torchrl.ltl import ACTIONS, BASE_ATOMS, Formula, parse, simplify
from ltl_torchrl.models.parser import Parser as ParserModel
from ltl_torchrl.models.planner import CompositionalPlanner
from ltl_torchrl.models.planner_api import planner_formulas, rollout
from ltl_torchrl.models.planner_checkpoint import load_planner
from ltl_torchrl.train.checkpoint import CheckpointError, load_checkpoint
from ltl_torchrl.train.common import PACKAGE_DIR

__all__ = ["CHECKPOINTS_ENV", "Execution", "ParseResult", "Parser", "Planner", "find_checkpoint",
           "negation_words", "random_map"]

CHECKPOINTS_ENV = "LTL_TORCHRL_CHECKPOINTS"  # a directory searched before the checkout's
SOURCE_ROOT = PACKAGE_DIR.parent  # the source checkout, when the package runs from one
NEGATIONS = frozenset({"avoid", "avoiding", "never", "not", "don't", "dont", "doesn't",
                       "without"})
# the next word (past "ever" / "a") that makes a negator mean "keep": never stop, do not
# ever stop, without a break, without exception
KEEPING = frozenset({"stop"})
KEEPING_WITHOUT = frozenset({"interruption", "exception", "break", "pause"})


def checkpoint_dirs() -> list[Path]:
    """Where released names are looked up: ``$LTL_TORCHRL_CHECKPOINTS`` when set, then the
    ``checkpoints/`` of the source checkout."""
    env = os.environ.get(CHECKPOINTS_ENV)
    return ([Path(env).expanduser()] if env else []) + [SOURCE_ROOT / "checkpoints"]


def find_checkpoint(name: str | os.PathLike, prefix: str) -> Path:
    """The file of a checkpoint given by path or by released name.

    A name without ``/`` or ``.pt`` is released: ``prefix-name.pt`` or ``name.pt`` in
    :func:`checkpoint_dirs`. A relative path is taken from the working directory, else from
    the source checkout (so ``checkpoints/planner.pt`` works from anywhere in a checkout).

    >>> find_checkpoint("supervised", "parser").name, find_checkpoint("planner", "planner").name
    ('parser-supervised.pt', 'planner.pt')
    """
    text = os.fspath(name)
    if "/" in text or text.endswith(".pt"):
        path = Path(text).expanduser()
        for p in (path, SOURCE_ROOT / path):
            if p.is_file():
                return p
        raise CheckpointError(f"checkpoint {path} does not exist")
    dirs = checkpoint_dirs()
    for d in dirs:
        for p in (d / f"{prefix}-{text}.pt", d / f"{text}.pt"):
            if p.is_file():
                return p
    released = sorted({p.stem.removeprefix(f"{prefix}-") for d in dirs
                       for p in d.glob(f"{prefix}*.pt")})
    raise CheckpointError(
        f"no released {prefix} checkpoint {text!r} in {', '.join(map(str, dirs))} (released: "
        f"{', '.join(released) or 'none'}); pass a path, or set ${CHECKPOINTS_ENV}")


def negation_words(sentence: str) -> list[str]:
    """The words of ``sentence`` that negate, except in ``never stop``/``do not (ever) stop``
    and ``without interruption`` / ``exception`` / ``a break`` (which mean "keep").

    >>> negation_words("never stop holding the pear without a break, and do not go to the flag")
    ['not']
    """
    words = tokenize(sentence)
    out = []
    for i, w in enumerate(words):
        after = next((x for x in words[i + 1: i + 3] if x not in ("ever", "a")), None)
        keeping = KEEPING_WITHOUT if w == "without" else KEEPING
        if w in NEGATIONS and after not in keeping:
            out.append(w)
    return out


@dataclass(frozen=True)
class ParseResult:
    """One parsed sentence.

    ``formula``: the best formula, simplified; ``decoded``: that formula as the model decoded
    it; ``nbest``: ``(simplified formula, log-probability)`` of the beam, best first (for a
    weakly supervised parser with atom names, those that mention every object the sentence
    names come first: ``models.Parser.named_first``), each formula once (the score of its best
    decoding); ``unknown_words``: words without a meaning
    to the parser (outside its training words; with frozen embeddings also outside GloVe and
    without a near spelling, ``models.Parser.meaning``); ``unseen_words``: words outside its
    training words read by their pretrained vector or nearest spelling (frozen embeddings: a
    ``banana`` reads as the nearest object the parser knows); ``guess``: there were unknown words or
    none at all, so the formula is a guess; ``negation_unsupported``: the sentence negates but
    the parser has no ``!``, so its formula cannot say so and may mean the opposite;
    ``notes``: all of that, for people.
    """

    sentence: str
    formula: Formula
    decoded: Formula
    nbest: tuple[tuple[Formula, float], ...]
    unknown_words: tuple[str, ...] = ()
    unseen_words: tuple[str, ...] = ()
    guess: bool = False
    negation_unsupported: bool = False
    notes: tuple[str, ...] = ()

    def __str__(self) -> str:
        return str(self.formula)

    def to_json(self) -> dict:
        """A JSON-ready dict (the ``python -m ltl_torchrl.parse`` JSON-lines rows)."""
        row = {"sentence": self.sentence, "formula": str(self.formula),
               "decoded": str(self.decoded),
               "nbest": [{"formula": str(f), "log_prob": round(s, 4)} for f, s in self.nbest],
               "guess": self.guess, "negation_unsupported": self.negation_unsupported}
        if self.unknown_words:
            row["unknown_words"] = list(self.unknown_words)
        if self.unseen_words:
            row["unseen_words"] = list(self.unseen_words)
        if self.notes:
            row["note"] = "; ".join(self.notes)
        return row


class Parser:
    """A trained parser: sentences in, :class:`ParseResult` out (``decode``: ``beam`` search
    of width ``beam``, ``greedy``, whose n-best is its one formula, or ``mbr``, the beam with
    its minimum-Bayes-risk choice by execution first, docs/spec.md §5.11)."""

    def __init__(self, model: ParserModel, beam: int = 10, decode: str = "beam"):
        if decode not in ("beam", "greedy", "mbr"):
            raise ValueError(f"unknown decoding {decode!r} (beam, greedy, mbr)")
        if beam < 1:
            raise ValueError(f"the beam width must be >= 1, got {beam}")
        self.model, self.beam, self.decode = model.eval(), beam, decode

    @classmethod
    def load(cls, name: str | os.PathLike = "supervised", beam: int = 10,
             decode: str = "beam") -> Parser:
        """A released parser by name (``supervised``, ``iml-gen``, ...) or a checkpoint path."""
        payload = load_checkpoint(find_checkpoint(name, "parser"), kind="parser")
        return cls(ParserModel.from_payload(payload), beam, decode)

    @property
    def negation(self) -> bool:
        """Whether the formula vocabulary has ``!``."""
        return "!" in self.model.formulas.index

    @overload
    def parse(self, sentences: str) -> ParseResult: ...
    @overload
    def parse(self, sentences: Sequence[str]) -> list[ParseResult]: ...

    def parse(self, sentences: str | Sequence[str]) -> ParseResult | list[ParseResult]:
        """The result for one sentence, or a list of results for a list (one batch)."""
        if isinstance(sentences, str):
            return self.parse([sentences])[0]
        sentences = list(sentences)
        return [self._result(s, nbest) for s, nbest in zip(sentences, self.model.nbest(
            sentences, self.decode, self.beam), strict=True)]

    def _result(self, sentence: str, candidates: list[tuple[Formula, float]]) -> ParseResult:
        nbest: dict[Formula, float] = {}
        for f, score in candidates:
            nbest.setdefault(simplify(f), score)
        words = tokenize(sentence)
        unknown = tuple(dict.fromkeys(self.model.unknown(sentence)))
        meanings = {w: self.model.meaning(w) for w in words}
        respelled = {w: m for w, m in meanings.items() if m not in (w, None)}
        unseen = tuple(w for w, m in meanings.items()
                       if m is not None and w not in self.model.words.index)
        negated = negation_words(sentence)
        unsupported = bool(negated) and not self.negation
        notes = []
        if not words:
            notes.append("no words in the input; the formula is the model's guess for an empty "
                         "command")
        elif len(unknown) == len(set(words)):
            notes.append("none of the words is known to the model; the formula is a guess")
        elif unknown:
            notes.append(f"words outside the parser's vocabulary: {', '.join(unknown)}; the "
                         "formula is a guess")
        if unseen:
            notes.append("never seen in training, read by their pretrained meaning: "
                         + ", ".join(f"{w} (as {respelled[w]})" if w in respelled else w
                                     for w in unseen))
        if len(words) > self.model.config.max_words:
            notes.append(f"only the first {self.model.config.max_words} of {len(words)} words "
                         "were read")
        if unsupported:
            notes.append(f"the command negates ({', '.join(dict.fromkeys(negated))}) but this "
                         "parser cannot express negation (no '!' in its formulas): the formula "
                         "leaves it out and may mean the opposite")
        return ParseResult(sentence, next(iter(nbest)), candidates[0][0], tuple(nbest.items()),
                           unknown_words=unknown, unseen_words=unseen,
                           guess=not words or bool(unknown), negation_unsupported=unsupported,
                           notes=tuple(notes))


@dataclass(frozen=True)
class Execution:
    """A formula executed by the planner: ``actions`` (names of ``ACTIONS``), ``trace`` (the
    true propositions at steps ``0..steps``, ``closer_*`` included), ``success``, and
    ``frames``, one ``uint8 [H, W, 3]`` picture per step captioned with the formula, the
    verdict and the action, over a legend of the objects."""

    formula: Formula
    map: Map
    actions: tuple[str, ...]
    trace: tuple[frozenset[str], ...]
    success: bool
    frames: tuple[np.ndarray, ...]

    @property
    def steps(self) -> int:
        return len(self.actions)

    def save_gif(self, path: str | os.PathLike, fps: float = 2.0) -> None:
        """Write the frames as a looping GIF (``fps`` frames a second)."""
        save_gif(list(self.frames), path, fps)


class Planner:
    """A trained planner: executes formulas on maps, greedily, under the task semantics
    (:func:`~ltl_torchrl.models.planner_api.rollout`)."""

    def __init__(self, net: CompositionalPlanner):
        self.net = net.eval()

    @classmethod
    def load(cls, name: str | os.PathLike = "planner") -> Planner:
        """A released planner by name (``planner``, ``wide``, ...) or a checkpoint path."""
        path = find_checkpoint(name, "planner")
        try:
            return cls(load_planner(path))
        except (ValueError, RuntimeError, OSError) as err:
            raise CheckpointError(f"checkpoint {path} is not a planner checkpoint ({err})"
                                  ) from err

    def execute(self, formula: Formula | str | ParseResult, map_: Map | Mapping | str,
                horizon: int = W.HORIZON, cell: int = 32) -> Execution:
        """Run the planner on ``formula`` (a :class:`ParseResult` runs its ``formula``) from
        ``map_`` (a :class:`Map` or its JSON) for at most ``horizon`` steps."""
        f = formula.formula if isinstance(formula, ParseResult) else formula
        f = parse(f) if isinstance(f, str) else f
        m = map_ if isinstance(map_, Map) else Map.from_json(map_)
        out = rollout(self.net, [f], [m], greedy=True, horizon=horizon)
        actions = tuple(ACTIONS[a] for a in out["actions"][0])
        ok = bool(out["success"][0])
        caption = f"{f}: {'success' if ok else 'failure'} in {len(actions)} steps"
        frames = render_execution(m, actions, cell=cell, caption=caption, legend=True)
        return Execution(f, m, actions, tuple(out["traces"][0]), ok,
                         tuple(frames.permute(0, 2, 3, 1).numpy()))


def random_map(formula: Formula | str, seed: int = 0, draws: int = 32) -> Map:
    """A map drawn as the dataset draws them: the formula's objects always placed, every other
    one at random (:func:`~ltl_torchrl.envs.layout.sample_layout`), kept when the oracle finds
    a demonstration within the horizon and the formula does not already hold at the start;
    the first of ``draws`` such maps from a generator seeded with ``seed``.

    >>> m = random_map("F apple & F tree", seed=3)
    >>> {"apple", "tree"} <= set(m.objects)
    True
    """
    (grounded,) = planner_formulas([formula])
    objects = {a.removeprefix("closer_") for a in grounded.atoms()}
    gen = torch.Generator().manual_seed(seed)
    required = torch.tensor([[a in objects for a in BASE_ATOMS]] * draws)
    layout = sample_layout(draws, gen, required=required)
    found = solve_batch([grounded] * draws, layout, gen)
    for m, sol in zip(layout_to_maps(*layout), found, strict=True):
        if sol is not None and not sol.at_start:
            return m
    raise ValueError(f"none of {draws} maps lets {formula} be satisfied within {W.HORIZON} "
                     "steps (the oracle found no demonstration); pass a map")
