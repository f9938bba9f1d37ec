"""The stage registry: each stage's module has a ``Config`` dataclass (its schema) and ``run``."""

from __future__ import annotations

import importlib
from types import ModuleType

from omegaconf import DictConfig

from ltl_torchrl.trainer.common import ConfigError, validate

# Stage -> module. A table of names, not imports: `eval` and `report` live in the eval layer,
# which comes after the trainer, and are loaded only when launched.
STAGES = {
    "data": "ltl_torchrl.trainer.data",
    "planner": "ltl_torchrl.trainer.planner",
    "parser": "ltl_torchrl.trainer.parser",
    "eval": "ltl_torchrl.eval.stage",
    "report": "ltl_torchrl.eval.report",
    "pipeline": "ltl_torchrl.trainer.pipeline",
}


def stage_module(stage: str) -> ModuleType:
    """The module of ``stage``; an unknown name is a ConfigError."""
    if stage not in STAGES:
        raise ConfigError(f"unknown stage {stage!r}; expected one of {', '.join(STAGES)}")
    return importlib.import_module(STAGES[stage])


def run_stage(stage: str, cfg: DictConfig | dict):
    """Validate ``cfg`` against the stage's schema and run it; returns what the stage returns."""
    module = stage_module(stage)
    return module.run(validate(cfg, module.Config, stage))
