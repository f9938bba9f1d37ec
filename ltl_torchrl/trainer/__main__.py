"""``python -m ltl_torchrl.trainer [--config-name STAGE] [key=value ...]``: every stage, one entry.

Stages (one YAML each under ``configs/``): ``data``, ``planner``, ``parser``, ``eval``, ``report``
and ``pipeline`` (the default, chaining them). Each stage module defines a ``Config`` dataclass
(the schema: unknown keys and wrong types fail at start) and ``run(cfg)``.
"""

from __future__ import annotations

import importlib
import sys

import hydra
from omegaconf import DictConfig, OmegaConf

from ltl_torchrl.trainer.checkpoint import CheckpointError
from ltl_torchrl.trainer.common import CONFIG_DIR, ConfigError, validate

STAGES = ("data", "planner", "parser", "eval", "report", "pipeline")
USER_ERRORS = (ConfigError, CheckpointError, ValueError, FileNotFoundError, KeyError)


def run_stage(stage: str, cfg: DictConfig | dict):
    """Validate ``cfg`` against the stage's schema and run it; returns what the stage returns."""
    if stage not in STAGES:
        raise ConfigError(f"unknown stage {stage!r}; expected one of {', '.join(STAGES)}")
    module = importlib.import_module(f"ltl_torchrl.trainer.{stage}")
    return module.run(validate(cfg, module.Config, stage))


@hydra.main(config_path=str(CONFIG_DIR), config_name="pipeline", version_base=None)
def main(cfg: DictConfig) -> None:
    cfg = OmegaConf.to_container(cfg, resolve=True)
    stage = cfg.pop("stage", "pipeline")
    try:
        run_stage(stage, cfg)
    except USER_ERRORS as err:
        print(f"error: {err}", file=sys.stderr)
        sys.exit(2)


if __name__ == "__main__":
    main()
