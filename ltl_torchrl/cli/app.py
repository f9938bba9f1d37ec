"""``python -m ltl_torchrl.trainer [--config-name NAME] [group=option ...] [key=value ...]``
(``ltl-train``): the Hydra app, every training stage, one entry.

Stages: ``planner``, ``parser`` and ``pipeline`` (the default: data → parser → eval → report,
by the library functions of ``python -m ltl_torchrl.data generate`` and ``python -m
ltl_torchrl.eval``, the one command of each of those verbs). Each stage module defines a
``Config`` dataclass (the schema: unknown keys and wrong types fail at start) and ``run(cfg)``;
the schema's defaults are the stage's shipped recipe (``cli/stages.py:SCHEMAS``), and a config
name (``configs/NAME.yaml``) or a group option (``method=iml``, ``variant=open``,
``weak=rational``, ``logger=csv``; ``--help`` lists them) holds only what it changes. User
errors print one line and exit 2; set ``LTL_TORCHRL_DEBUG=1`` for the traceback.
"""

from __future__ import annotations

import itertools
import os
import sys

import hydra
from omegaconf import DictConfig, OmegaConf

from ltl_torchrl.cli.stages import STAGES, register_configs, run_stage
from ltl_torchrl.collectors import CollectorError
from ltl_torchrl.models.glove import GloveMissing
from ltl_torchrl.models.minilm import MiniLMMissing
from ltl_torchrl.train.checkpoint import CheckpointError
from ltl_torchrl.train.common import CONFIG_DIR, ConfigError

USER_ERRORS = (ConfigError, CheckpointError, CollectorError, GloveMissing, MiniLMMissing,
               ValueError, FileNotFoundError, KeyError)

__all__ = ["STAGES", "cli", "main", "run_stage"]

register_configs()  # the schemas' defaults, which configs/*.yaml start from


def _run(cfg: DictConfig) -> None:
    cfg = OmegaConf.to_container(cfg, resolve=True)
    stage = cfg.pop("stage", "pipeline")
    try:
        run_stage(stage, cfg)
    except USER_ERRORS as err:
        if os.environ.get("LTL_TORCHRL_DEBUG"):
            raise
        print(f"error: {err}", file=sys.stderr)
        sys.exit(2)


# Hydra names the job (and its log file, ``__main__.log``) after the task's module: that of
# the command, ``python -m ltl_torchrl.trainer``, not this one.
_run.__module__ = "ltl_torchrl.trainer.__main__"
main = hydra.main(config_path=str(CONFIG_DIR), config_name="pipeline", version_base=None)(_run)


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
            OmegaConf.to_container(compose(config_name=name, overrides=overrides), resolve=True)
    except (HydraException, OmegaConfBaseException) as err:
        lines = [ln.strip() for ln in str(err).splitlines() if ln.strip()] or [repr(err)]
        hint = lines[1:2] if len(lines) > 1 and not lines[1].endswith(":") else []
        if len(lines) > 2 and lines[1].startswith("Available options"):  # a group's options
            options = itertools.takewhile(lambda ln: not ln.endswith(":"), lines[2:])
            hint = [f"({lines[1][:-1].lower()}: {', '.join(options)})"]
        print("error: " + " ".join(lines[:1] + hint), file=sys.stderr)
        sys.exit(2)
    main()
