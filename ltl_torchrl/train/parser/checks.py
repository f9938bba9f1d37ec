"""The settings of weak supervision checked before anything runs (``train.parser.weak``): each
``weak.*`` range and the combinations that need another setting, as one ``ConfigError``."""

from __future__ import annotations

from ltl_torchrl.data.demonstrators import DEMONSTRATORS
from ltl_torchrl.losses.iml import WEIGHTINGS
from ltl_torchrl.losses.reinforce import BASELINES
from ltl_torchrl.train.common import ConfigError
from ltl_torchrl.train.parser.config import Config
from ltl_torchrl.train.parser.workers import collector_workers

REWARDS = ("planner", "accept", *DEMONSTRATORS)
SELECTIONS = ("exec", "reward")  # the validation metric that picks the exported epoch


def check(cfg: Config) -> None:
    """Raise ``ConfigError`` for the first bad ``weak.*`` value or combination."""
    w = cfg.weak
    if w.reward not in REWARDS:
        raise ConfigError(f"weak.reward={w.reward!r} is not one of {', '.join(REWARDS)}")
    if not 0 < w.demo_epsilon < 1:
        raise ConfigError(f"weak.demo_epsilon must be in (0, 1), got {w.demo_epsilon}")
    if w.maxent_slack < 0:
        raise ConfigError(f"weak.maxent_slack must be >= 0, got {w.maxent_slack}")
    if w.select not in SELECTIONS:
        raise ConfigError(f"weak.select={w.select!r} is not one of {', '.join(SELECTIONS)}")
    if w.baseline not in BASELINES:
        raise ConfigError(f"weak.baseline={w.baseline!r} is not one of {', '.join(BASELINES)}")
    if w.weighting not in WEIGHTINGS:
        raise ConfigError(f"weak.weighting={w.weighting!r} is not one of {', '.join(WEIGHTINGS)}")
    for key in ("samples", "commands", "budget_start", "budget_every", "memory", "fit_passes"):
        if getattr(w, key) < 1:
            raise ConfigError(f"weak.{key} must be >= 1, got {getattr(w, key)}")
    if cfg.method == "reinforce" and w.baseline == "mean" and w.samples < 2:
        raise ConfigError("weak.baseline=mean needs weak.samples >= 2")
    if cfg.loss.gen_coeff > 0 and not cfg.model.generator:
        raise ConfigError("loss.gen_coeff > 0 needs model.generator=true (or set it to 0)")
    if w.describe < 0:
        raise ConfigError(f"weak.describe must be >= 0, got {w.describe}")
    for key in ("describe", "lexicon"):
        if getattr(w, key) > 0 and cfg.method != "iml":
            raise ConfigError(f"weak.{key} > 0 ranks the IML memory: it needs method=iml")
    if w.lexicon < 0:
        raise ConfigError(f"weak.lexicon must be >= 0, got {w.lexicon}")
    if w.describe > 0 and w.lexicon > 0:
        raise ConfigError("weak.describe and weak.lexicon both rank the IML memory: set one "
                          "to 0")
    if w.edits < 0:
        raise ConfigError(f"weak.edits must be >= 0, got {w.edits}")
    if w.mine < 0 or not 1 <= w.mine_terms <= 3:
        raise ConfigError(f"weak.mine must be >= 0 and weak.mine_terms 1..3, got {w.mine} and "
                          f"{w.mine_terms}")
    if w.mine > 0 and cfg.method != "iml":
        raise ConfigError("weak.mine > 0 seeds the IML memory: it needs method=iml")
    if w.mine_constructions and w.mine <= 0:
        raise ConfigError("weak.mine_constructions adds terms to the mined formulas: it needs "
                          "weak.mine > 0")
    if w.beam < 0:
        raise ConfigError(f"weak.beam must be >= 0, got {w.beam}")
    if w.beam > 0 and cfg.method != "iml":
        raise ConfigError("weak.beam > 0 offers the parser's beam to the IML memory: it needs "
                          "method=iml")
    if w.rerank < 0 or w.rerank_pool < 1:
        raise ConfigError(f"weak.rerank must be >= 0 and weak.rerank_pool >= 1, got {w.rerank} "
                          f"and {w.rerank_pool}")
    if w.rerank > 0 and not (w.mine > 0 and w.named_atoms):
        raise ConfigError("weak.rerank > 0 ranks the formulas mined over the named atoms: it "
                          "needs weak.mine > 0 and weak.named_atoms=true")
    if w.compose < 0 or w.compose_from < 1:
        raise ConfigError(f"weak.compose must be >= 0 and weak.compose_from >= 1, got "
                          f"{w.compose} and {w.compose_from}")
    if w.compose > 0 and cfg.method != "iml":
        raise ConfigError("weak.compose > 0 offers composed formulas to the IML memory: it "
                          "needs method=iml")
    if w.recombine < 0:
        raise ConfigError(f"weak.recombine must be >= 0, got {w.recombine}")
    if w.recombine > 0 and cfg.method != "iml":
        raise ConfigError("weak.recombine > 0 joins remembered commands into new IML pseudo-gold "
                          f"pairs: it needs method=iml, got method={cfg.method}")
    if (w.compose > 0 or w.recombine > 0) and not (
            w.connectives and all(isinstance(x, str) and x.strip() for x in w.connectives)):
        raise ConfigError(f"weak.connectives must be a non-empty list of words with "
                          f"weak.compose or weak.recombine > 0, got {list(w.connectives)}")
    if w.edits > 0 and cfg.method != "iml":
        raise ConfigError("weak.edits > 0 searches around the IML memory: it needs method=iml")
    unknown = sorted(set(w.wraps) - {"F", "G", "X", "!"})
    if unknown:
        raise ConfigError(f"weak.wraps: {unknown} are not unary operators (F, G, X, !)")
    if w.memory_keep and w.memory_keep < w.memory:
        raise ConfigError(f"weak.memory_keep must be 0 or >= weak.memory={w.memory}, got "
                          f"{w.memory_keep}")
    if cfg.collector.kind == "multiasync" or (
            cfg.collector.kind in ("distributed", "ray") and not cfg.collector.sync):
        raise ConfigError(f"collector.kind={cfg.collector.kind} with stale batches: weak "
                          "training updates after every batch; use single, multisync, or "
                          "distributed / ray with collector.sync=true")
    if cfg.model.embeddings == "minilm" and cfg.collector.kind != "single":
        raise ConfigError("model.embeddings=minilm keeps each sentence's vectors in the "
                          "trainer's parser only: weak training with it needs "
                          "collector.kind=single")
    workers = collector_workers(cfg)
    if w.commands % workers:
        raise ConfigError(f"weak.commands={w.commands} must be a multiple of "
                          f"collector.num_workers={workers} (each worker parses its share)")
