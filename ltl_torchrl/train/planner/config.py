"""The planner stage's schema (one dataclass per group), its shipped recipe and its checks.

:class:`Recipe` is the stage's schema: its defaults are the recipe of
``checkpoints/planner-narrow.pt``, so ``configs/planner.yaml`` names no setting and
``configs/planner_{wide,more,rl,everyday}.yaml`` only what they change. :class:`Config` keeps the
settings of the released code (Kuo et al.: A2C with RMSprop, reinforcement learning only, no
memory), the base that programmatic runs (the tests' tiny configs) and
``train.planner.pretrain.recipe_differences`` (keys an older export lacks) start from."""

from __future__ import annotations

from dataclasses import dataclass, field

import torch

from ltl_torchrl.collectors.factory import CollectorConfig
from ltl_torchrl.losses.a2c import A2CConfig
from ltl_torchrl.models.planner_arch import PlannerConfig
from ltl_torchrl.train.common import ConfigError
from ltl_torchrl.train.loggers import LoggerConfig
from ltl_torchrl.train.planner.utils import EnvConfig


@dataclass
class ModelConfig:
    """The ``model`` group: the planner's sizes (docs/spec.md §4.1 defaults: 64 / 64 / 32; memory
    off)."""

    obs_hidden: int = 64
    rnn_hidden: int = 64
    out_state: int = 32
    detach_state: bool = False
    memory_hidden: int = 0
    init: str = ""  # a planner file (another run's run.export) whose weights start this run

    def planner(self) -> PlannerConfig:
        return PlannerConfig(obs_hidden=self.obs_hidden, rnn_hidden=self.rnn_hidden,
                             out_state=self.out_state, detach_state=self.detach_state,
                             memory_hidden=self.memory_hidden)


@dataclass
class OptimConfig:
    """The ``optim`` group (released: RMSprop, lr 1e-3, gradient norm clipped at 0.5)."""

    name: str = "rmsprop"  # "rmsprop" or "adam"
    lr: float = 1e-3
    alpha: float = 0.99  # RMSprop smoothing constant
    eps: float = 1e-5
    max_grad_norm: float = 0.5
    anneal_lr: bool = False  # linear decay to 0 over train.total_frames


@dataclass
class TrainConfig:
    """The ``train`` group: budget and schedules."""

    total_frames: int = 2_000_000
    max_minutes: float | None = None  # training wall-clock budget, summed over restarts
    minibatches: int = 1  # updates per batch, on disjoint sets of rows
    epochs: int = 1  # passes over each batch (a new row split each); > 1 wants loss.kind=ppo
    entropy_coeff_final: float | None = None  # linear anneal of loss.entropy_coeff to this
    bc_coeff: float = 0.0  # each RL update also minimises bc_coeff x the NLL of the oracle's
    #                        actions on a replay-buffer batch of demonstrations (0: off)


@dataclass
class ImitationConfig:
    """The ``imitation`` group: behaviour cloning of oracle demonstrations before A2C/PPO
    (:mod:`ltl_torchrl.losses.imitation`; beyond the paper, ``epochs=0`` turns it off)."""

    epochs: int = 0  # passes over the demonstrations (0: none, as the released code)
    demos: int = 20000  # oracle demonstrations of training formulas, cached in the run dir
    batch_size: int = 256  # demonstrations per Adam step (of similar length)
    lr: float = 1.0e-3  # learning rate of these steps (then optim.lr for A2C/PPO)
    max_grad_norm: float = 5.0  # gradient clipping of these steps
    critic_coeff: float = 0.5  # weight of the critic's regression on the demo returns
    labels: str = "demo"  # demo: the oracle's actions | expert: relabelled by dagger.expert


@dataclass
class DaggerConfig:
    """The ``dagger`` group: rounds of DAgger after behaviour cloning (the planner executes
    demonstration tasks, the oracle labels every state it visits, with every tied action, and
    imitation continues over the demonstrations and all labelled executions so far)."""

    rounds: int = 0  # 0: behaviour cloning only
    episodes: int = 20000  # executions per round, of tasks drawn from the demonstrations
    epochs: int = 1  # imitation epochs over the aggregate after each round
    greedy: bool = False  # execute greedily (else sample from the planner)
    lr: float = 3.0e-4  # learning rate of these epochs (behaviour cloning: imitation.lr)
    expert: str = "oracle"  # labels: oracle (sees the map) or belief (sees what was seen)
    samples: int = 8  # belief: consistent maps per labelled state
    position: bool = False  # belief: the expert also knows where the robot stands
    demos: bool = True  # keep the behaviour-cloning demonstrations in the aggregate
    init: str = ""  # another run's dagger.pt: its labelled executions start the aggregate


@dataclass
class EvalConfig:
    """The ``eval`` group: held-out sets (``planner_utils``) and how often to evaluate."""

    interval: int = 25  # iterations between greedy evaluations (0: only at the end)
    per_class: int = 100  # items per class set
    general: int = 200  # items of general formulas
    constructions: int = 0  # items of each of ltl.CONSTRUCTIONS (sequence, until, avoid)
    seed: int = 2020  # seed of the held-out sets (formulas and maps)


@dataclass
class RunConfig:
    """The ``run`` group: where the run lives and what it leaves."""

    root: str = "runs"
    name: str = "planner"
    checkpoint_interval: int = 10  # iterations between checkpoints
    resume: bool = True  # continue from runs/<name>/checkpoint.pt when it exists
    export: str = ""  # path of the released planner file (and its .json); "" = none


@dataclass
class Config:
    """The settings of the released code (the base of :class:`Recipe`, module doc)."""

    seed: int = 0
    threads: int = 1
    env: EnvConfig = field(default_factory=EnvConfig)
    model: ModelConfig = field(default_factory=ModelConfig)
    collector: CollectorConfig = field(default_factory=CollectorConfig)
    loss: A2CConfig = field(default_factory=A2CConfig)
    imitation: ImitationConfig = field(default_factory=ImitationConfig)
    dagger: DaggerConfig = field(default_factory=DaggerConfig)
    optim: OptimConfig = field(default_factory=OptimConfig)
    train: TrainConfig = field(default_factory=TrainConfig)
    eval: EvalConfig = field(default_factory=EvalConfig)
    logger: LoggerConfig = field(default_factory=LoggerConfig)
    run: RunConfig = field(default_factory=RunConfig)


@dataclass
class Recipe(Config):
    """The planner stage's schema, whose defaults are the shipped recipe: a memory of the cells
    seen, 10 epochs of behaviour cloning of the oracle, then 8 DAgger rounds labelled by the
    window-limited expert, no reinforcement learning (``checkpoints/planner-narrow.pt``, ~2 h on 2
    cores; docs/planner.md says why each setting departs from the released code's,
    :class:`Config`). A PPO stage after imitation (``train.max_minutes > 0``) has these settings."""

    env: EnvConfig = field(default_factory=lambda: EnvConfig(
        max_nodes=32,  # grounded trees of <= 16-symbol formulas have <= 32 nodes (released: 48)
    ))
    model: ModelConfig = field(default_factory=lambda: ModelConfig(
        memory_hidden=64,  # also read the memory of the cells seen (docs/spec.md §2.6)
    ))
    loss: A2CConfig = field(default_factory=lambda: A2CConfig(
        kind="ppo",  # TorchRL ClipPPOLoss (a2c: checkpoints/planner-a2c.pt)
        entropy_coeff=0.05,  # released: 0.1, annealed to train.entropy_coeff_final
        normalize_advantage=True,
        bptt=False,  # gradients stop at the stored recurrent state
    ))
    imitation: ImitationConfig = field(default_factory=lambda: ImitationConfig(
        epochs=10,  # released: 0 (RL only)
        demos=80000,
        batch_size=128,
    ))
    dagger: DaggerConfig = field(default_factory=lambda: DaggerConfig(
        rounds=8,
        episodes=10000,  # executions per round
        expert="belief",  # the window-limited expert: sees only the cells seen so far
    ))
    optim: OptimConfig = field(default_factory=lambda: OptimConfig(
        name="adam",  # released: rmsprop
    ))
    train: TrainConfig = field(default_factory=lambda: TrainConfig(
        total_frames=5_000_000,
        max_minutes=0.0,  # PPO budget after imitation; 0: none, as for every imitation-trained
        #                   planner in checkpoints/ (fine-tuning measured neutral to harmful:
        #                   configs/planner_rl.yaml, docs/planner.md); RL only (planner-a2c): 42
        minibatches=16,  # 16 updates of 128 frames per 2048-frame batch (released: 1)
        epochs=2,  # passes over each batch (planner-a2c: 1)
        entropy_coeff_final=0.01,
    ))
    run: RunConfig = field(default_factory=lambda: RunConfig(
        export="checkpoints/planner-narrow.pt",  # the released file (check_export guards it)
    ))


def check_config(cfg: Config) -> None:
    workers = 1 if cfg.collector.kind == "single" else cfg.collector.num_workers
    rows = cfg.env.n_envs * workers
    if cfg.collector.frames_per_batch % rows:
        raise ConfigError(
            f"collector.frames_per_batch={cfg.collector.frames_per_batch} must be a multiple of "
            f"env.n_envs x workers = {rows} (every row collects the same number of steps)"
        )
    if cfg.collector.kind == "multiasync":
        raise ConfigError("collector.kind=multiasync gives stale batches; A2C is on-policy: "
                          "use single or multisync")
    if (cfg.loss.kind == "ppo" and cfg.collector.kind == "distributed"
            and cfg.collector.launcher != "mp"):
        raise ConfigError("loss.kind=ppo needs the collected action_log_prob, which remote "
                          f"workers (collector.launcher={cfg.collector.launcher}) do not return "
                          "with torchrl 0.14.1: use loss.kind=a2c train.epochs=1")
    if cfg.optim.name not in ("rmsprop", "adam"):
        raise ConfigError(f"optim.name must be 'rmsprop' or 'adam', got {cfg.optim.name!r}")
    if not 1 <= cfg.train.minibatches <= rows:
        raise ConfigError(f"train.minibatches must be in [1, {rows}]")
    if cfg.train.epochs < 1:
        raise ConfigError("train.epochs must be >= 1")
    if cfg.imitation.epochs < 0 or imitation_epochs(cfg) and (
            cfg.imitation.demos < 1 or cfg.imitation.batch_size < 1):
        raise ConfigError("imitation.epochs must be >= 0, and with imitation (epochs or "
                          "dagger.rounds > 0) imitation.demos and imitation.batch_size must be "
                          ">= 1")
    if cfg.dagger.rounds < 0 or cfg.dagger.rounds and (
            cfg.dagger.episodes < 1 or cfg.dagger.epochs < 1):
        raise ConfigError("dagger.rounds must be >= 0, and with rounds > 0 dagger.episodes and "
                          "dagger.epochs must be >= 1")
    if cfg.train.bc_coeff < 0 or cfg.train.bc_coeff and (
            cfg.imitation.demos < 1 or cfg.imitation.batch_size < 1):
        raise ConfigError("train.bc_coeff must be >= 0, and > 0 needs imitation.demos and "
                          "imitation.batch_size >= 1 (the demonstrations it imitates)")
    if cfg.imitation.labels not in ("demo", "expert"):
        raise ConfigError(f"imitation.labels must be demo or expert, got "
                          f"{cfg.imitation.labels!r}")
    if cfg.dagger.expert not in ("oracle", "belief") or cfg.dagger.samples < 1:
        raise ConfigError(f"dagger.expert must be oracle or belief (got {cfg.dagger.expert!r}) "
                          f"and dagger.samples >= 1 (got {cfg.dagger.samples})")
    if cfg.loss.kind not in ("a2c", "ppo"):
        raise ConfigError(f"loss.kind must be 'a2c' or 'ppo', got {cfg.loss.kind!r}")
    if cfg.model.memory_hidden < 0:
        raise ConfigError(f"model.memory_hidden must be >= 0 (0: no memory input), got "
                          f"{cfg.model.memory_hidden}")


def imitation_epochs(cfg: Config) -> int:
    """Imitation epochs in all: behaviour cloning, then ``dagger.epochs`` per DAgger round."""
    return cfg.imitation.epochs + cfg.dagger.rounds * cfg.dagger.epochs


def make_optimizer(cfg: OptimConfig, params) -> torch.optim.Optimizer:
    """Adam or RMSprop with the ``foreach`` (multi-tensor) implementation: the same updates,
    bit for bit, as the single-tensor loop PyTorch uses by default on CPU, in fewer ops."""
    if cfg.name == "adam":
        return torch.optim.Adam(params, lr=cfg.lr, eps=cfg.eps, foreach=True)
    return torch.optim.RMSprop(params, lr=cfg.lr, alpha=cfg.alpha, eps=cfg.eps, foreach=True)
