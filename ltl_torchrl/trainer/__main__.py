"""``python -m ltl_torchrl.trainer [--config-name STAGE] [key=value ...]``: every stage, one entry.

Stages (one YAML each under ``configs/``): ``data``, ``planner``, ``parser``, ``eval``, ``report``
and ``pipeline`` (the default, chaining them). Each stage module defines a ``Config`` dataclass
(the schema: unknown keys and wrong types fail at start) and ``run(cfg)``. User errors print
one line and exit 2; set ``LTL_TORCHRL_DEBUG=1`` for the traceback.
"""

from __future__ import annotations

import os
import sys

import hydra
from omegaconf import DictConfig, OmegaConf

from ltl_torchrl.trainer.checkpoint import CheckpointError
from ltl_torchrl.trainer.common import CONFIG_DIR, ConfigError
from ltl_torchrl.trainer.stages import STAGES, run_stage

USER_ERRORS = (ConfigError, CheckpointError, ValueError, FileNotFoundError, KeyError)

__all__ = ["STAGES", "main", "run_stage"]


@hydra.main(config_path=str(CONFIG_DIR), config_name="pipeline", version_base=None)
def main(cfg: DictConfig) -> None:
    cfg = OmegaConf.to_container(cfg, resolve=True)
    stage = cfg.pop("stage", "pipeline")
    try:
        run_stage(stage, cfg)
    except USER_ERRORS as err:
        if os.environ.get("LTL_TORCHRL_DEBUG"):
            raise
        print(f"error: {err}", file=sys.stderr)
        sys.exit(2)


if __name__ == "__main__":
    main()
