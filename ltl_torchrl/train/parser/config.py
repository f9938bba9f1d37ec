"""The parser stage's schema (``configs/parser*.yaml``): every setting of supervised, seq2seq
and weakly supervised parser training, with its default, and the checks that need only it.

The defaults are the shipped supervised recipe (``configs/parser.yaml`` names no setting); the
Hydra groups of ``configs/`` hold what other recipes change: ``method/`` (the weak methods'
smaller model and budget), ``weak/`` (the released weak parsers' reward and memory),
``variant/parser/`` (the data directory and what goes with it) and ``logger/``."""

from __future__ import annotations

from dataclasses import dataclass, field

from ltl_torchrl.collectors import CollectorConfig
from ltl_torchrl.data import Command, load_commands
from ltl_torchrl.models import ParserConfig
from ltl_torchrl.models.seq2seq import Seq2SeqConfig
from ltl_torchrl.train.common import REPO_ROOT, ConfigError, repo_path, require_file
from ltl_torchrl.train.loggers import LoggerConfig


@dataclass
class DataConfig:
    dir: str = "data/machine"  # {train,val}.jsonl (relative paths: from the repo root)
    paraphrases: int = 0  # supervised: this many more training pairs from the dataset's grammar
    #                       (data/paraphrase.py: no validation or test formula, no test word)


@dataclass
class OptimConfig:
    lr: float = 1e-3
    lr_decay: float = 1.0  # the learning rate of epoch e (0-based) is lr * lr_decay ** e
    batch_size: int = 32
    epochs: int = 40
    grad_clip: float = 5.0


@dataclass
class LossConfig:
    gen_coeff: float = 0.1  # α of J_GEN (0: no generator term)


@dataclass
class WeakConfig:
    """Weak supervision (``method=reinforce | iml``): exploration, reward, schedules."""

    planner: str = "checkpoints/planner-wide.pt"  # the planner of R(z, E) with reward=planner
    #                 (docs/spec.md §5): the committed weak parsers' (checkpoints/planner.pt plans)
    reward: str = "planner"  # the demonstrator model of R(z, E): planner (the paper's: the
    #                          learned planner's likelihood) | rational | maxent (exact models,
    #                          data/demonstrators.py) | accept (1 if every demo is accepted)
    demo_epsilon: float = 0.01  # rational / maxent: weight of off-model behaviour (ε)
    maxent_slack: int = 2  # maxent: steps beyond each demo's length in the episode count
    select: str = "exec"  # the exported epoch's validation criterion: exec (ties: reward) |
    #                       reward (the mean R of greedy parses; ties: exec)
    early_factor: float = 1.0  # R(z, E) * this when z accepts a demo before its end (an
    #                 episode would stop there, docs/spec.md §2.7); 1: §5.5, 0: such z earn 0
    size_decay: float = 1.0  # R(z, E) * size_decay ** (tokens of z): simplicity prior (1: off)
    samples: int = 16  # K formulas per command per batch (the paper's IML: 128)
    commands: int = 64  # B commands per collector batch
    epsilon: float = 0.15  # ε-dithering at epoch 0 ...
    epsilon_final: float = 0.15  # ... linearly to this at the last epoch
    budget_start: int = 5  # curriculum: formula length budget (tokens) at epoch 0,
    budget_step: int = 3  # + this ...
    budget_every: int = 2  # ... every this many epochs (the paper: 3 every 10), up to max_len
    gen_warmup: int = 0  # α of J_GEN grows linearly from 0 over this many epochs (0: constant)
    baseline: str = "mean"  # reinforce: mean (leave-one-out over the K samples) | learned
    memory: int = 4  # iml: pseudo-gold formulas kept per command
    weighting: str = "uniform"  # iml: uniform (β = 0) | reward | best | marginal (MML)
    fit_passes: int = 4  # iml: passes over the memory after each exploration round
    describe: float = 0.0  # iml: λ, rank the memory by log R + λ log p(x | z) (0: by R)
    lexicon: float = 0.0  # iml: λ, rank the memory by log R + λ log p(x | z) of a word-
    #                 alignment lexicon fitted by EM to the tied best formulas (0: by R)
    memory_keep: int = 0  # iml: formulas ranked per command, the `memory` best trained (0: memory)
    edits: int = 0  # iml: neighbours of each best formula rewarded per epoch, ranked by the
    #                 reward's factors and the describer when on (0: off)
    beam: int = 0  # iml: after each exploration round from epoch 2 on, the parser's beam of
    #                this width over every command is rewarded and offered to the memory (0: off)
    rerank: int = 0  # iml: from epoch 2 on, the parser's log p(z | x) picks this many of each
    #                command's `rerank_pool` smallest mined formulas over its named atoms (not
    #                in the memory), rewarded and offered to the memory (0: off)
    rerank_pool: int = 128  # iml rerank: mined formulas per command the parser ranks
    compose: int = 0  # iml: from epoch 2 on, each command with `compose_from` connectives
    #                or more cut at one or two of them, every part parsed (this many beam
    #                readings each), and the parts' readings joined by & and | are rewarded
    #                and offered to the memory (0: off)
    compose_from: int = 4  # iml compose / recombine: the fewest connectives of a long
    #                command (compose cuts it; recombine joins only shorter ones)
    compose_lexicon: bool = False  # iml compose: the lexicon also learns from the joins
    #                composition offered (false: it skips them)
    recombine: int = 0  # iml: each fit also trains on this many new commands joined from
    #                two remembered ones with fewer than `compose_from` connectives: "A and
    #                B" means (z_A) & (z_B), "A or B" (z_A) | (z_B), z the best formulas (0: off)
    recombine_long: bool = True  # iml recombine: the commands with `compose_from`
    #                connectives or more fit their own memory too (false: left out)
    connectives: list[str] = field(default_factory=lambda: ["and", "or"])  # iml compose:
    #                the words that may join two clauses
    mine: int = 0  # iml: mined formulas per command offered to the memory before the first
    #                fit (ltl/mining.py; 0: off)
    mine_terms: int = 3  # iml: most temporal terms in a mined formula (1..3)
    mine_constructions: bool = False  # iml: mined terms also sequence (F (a & F b)) and
    #                 until (a U b) pairs of atoms (the everyday grammar's constructions)
    named_atoms: bool = False  # learn which atom each word names from where the
    #                 demonstrations go (models.lexicon.atom_names): with mine > 0 the memory is
    #                 first offered mined formulas over all of them, and the exported parser's
    #                 beam puts the candidates that mention them all first
    wraps: list[str] = field(default_factory=list)  # iml edits: unary operators that may
    #                 wrap a subformula (e.g. [F, G]; empty: the search never adds one)


@dataclass
class RunConfig:
    root: str = "runs"
    name: str = "parser-supervised"
    resume: bool = True
    max_minutes: float = 20.0  # stop after the epoch that crosses this budget (over restarts)
    export: str = "checkpoints/parser-supervised.pt"  # the released (best validation) model
    overwrite: bool = False  # true: the export may replace a released file in checkpoints/


@dataclass
class Config:
    method: str = "supervised"  # supervised | seq2seq | reinforce | iml
    seed: int = 0
    threads: int = 1
    data: DataConfig = field(default_factory=DataConfig)
    model: ParserConfig = field(default_factory=ParserConfig)
    seq2seq: Seq2SeqConfig = field(default_factory=Seq2SeqConfig)
    optim: OptimConfig = field(default_factory=OptimConfig)
    loss: LossConfig = field(default_factory=LossConfig)
    weak: WeakConfig = field(default_factory=WeakConfig)
    collector: CollectorConfig = field(default_factory=CollectorConfig)
    run: RunConfig = field(default_factory=RunConfig)
    logger: LoggerConfig = field(default_factory=LoggerConfig)


def load_splits(cfg: Config, need_formula: bool) -> tuple[list[Command], list[Command]]:
    """The train and validation commands of ``cfg.data.dir`` (``need_formula``: required)."""
    d = repo_path(cfg.data.dir)
    train, val = (load_commands(require_file(d / f"{s}.jsonl", f"{s} split"), need_formula)
                  for s in ("train", "val"))
    for name, split in (("train", train), ("val", val)):
        if not split:  # no validation: no epoch could be chosen to export
            raise ConfigError(f"{d / name}.jsonl has no commands")
    return train, val


def check_run(run: RunConfig) -> None:
    """Refuse, before anything is written, a time budget that trains nothing and an export
    that would replace a released file (``checkpoints/``) unless ``run.overwrite``."""
    if not run.max_minutes > 0:
        raise ConfigError(f"run.max_minutes must be > 0, got {run.max_minutes}")
    export = repo_path(run.export).resolve()
    released = (REPO_ROOT / "checkpoints").resolve()
    if export.is_file() and export.is_relative_to(released) and not run.overwrite:
        raise ConfigError(f"run.export={run.export} is a released file: export elsewhere "
                          f"(e.g. run.export=runs/{run.name}/parser.pt) or pass "
                          "run.overwrite=true to replace it")
