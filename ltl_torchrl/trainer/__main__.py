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

from ltl_torchrl.collectors import CollectorError
from ltl_torchrl.models.glove import GloveMissing
from ltl_torchrl.models.minilm import MiniLMMissing
from ltl_torchrl.trainer.checkpoint import CheckpointError
from ltl_torchrl.trainer.common import CONFIG_DIR, ConfigError
from ltl_torchrl.trainer.stages import STAGES, run_stage

USER_ERRORS = (ConfigError, CheckpointError, CollectorError, GloveMissing, MiniLMMissing,
               ValueError, FileNotFoundError, KeyError)

__all__ = ["STAGES", "cli", "main", "run_stage"]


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


def cli() -> None:
    """The command line: its overrides are composed once up front, so that a bad one (an
    unknown key, a wrong value) is one ``error:`` line and exit 2, not Hydra's report; Hydra's
    own flags (``--help``, ``--cfg``, ``-m``) go straight to it."""
    from hydra import compose, initialize_config_dir
    from hydra.errors import HydraException
    from omegaconf.errors import OmegaConfBaseException

    name, overrides, args = "pipeline", [], sys.argv[1:]
    while args:
        arg = args.pop(0)
        if arg in ("--config-name", "-cn") and args:
            name = args.pop(0)
        elif arg.startswith("--config-name="):
            name = arg.split("=", 1)[1]
        elif arg.startswith("-"):
            return main()
        else:
            overrides.append(arg)
    try:
        with initialize_config_dir(str(CONFIG_DIR), version_base=None):
            compose(config_name=name, overrides=overrides)
    except (HydraException, OmegaConfBaseException) as err:
        lines = [ln.strip() for ln in str(err).splitlines() if ln.strip()] or [repr(err)]
        hint = lines[1:2] if len(lines) > 1 and not lines[1].endswith(":") else []
        print("error: " + " ".join(lines[:1] + hint), file=sys.stderr)
        sys.exit(2)
    main()


if __name__ == "__main__":
    cli()
