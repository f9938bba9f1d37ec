"""The stage registry of ``python -m ltl_torchrl.trainer``: each stage's module has a ``Config``
dataclass (its schema) and ``run``.

The stages are the training ones, ``planner`` and ``parser``, and ``pipeline`` (the default),
which chains data → parser → eval → report by calling the library functions of the
``python -m ltl_torchrl.data`` and ``python -m ltl_torchrl.eval`` command lines (its ``data``,
``eval`` and ``report`` sections: :data:`SECTIONS`).

Every setting has one source: a schema, whose defaults are the shipped recipe (:data:`SCHEMAS`).
:func:`register_configs` stores those defaults for Hydra as the configs ``_parser``,
``_planner``, ``_pipeline`` and, for the pipeline's sections, ``_data``, ``_eval`` and
``_report``, which the YAML files of ``configs/`` start from, so that a YAML file holds only
what it changes. ``_data``, ``_parser`` and ``_planner`` also apply what the data variant
changes in them, ``configs/variant/<name>/<variant>`` (when there is such a file): the config
that includes one chooses ``variant`` after it.
"""

from __future__ import annotations

import importlib
from types import ModuleType

from omegaconf import DictConfig, OmegaConf

from ltl_torchrl.train.common import CONFIG_DIR, ConfigError, validate

# Stage -> module. A table of names, not imports: a stage is loaded only when launched (its
# schema: when the command line starts, register_configs).
STAGES = {
    "planner": "ltl_torchrl.train.planner.pretrain",
    "parser": "ltl_torchrl.train.parser.stage",
    "pipeline": "ltl_torchrl.cli.pipeline",
}

# The pipeline's sections that are not stages -> "module:class" of their schema.
SECTIONS = {
    "data": "ltl_torchrl.cli.pipeline:DataConfig",
    "eval": "ltl_torchrl.cli.pipeline:EvalConfig",
    "report": "ltl_torchrl.cli.pipeline:ReportConfig",
}

# Name -> "module:class" of its schema, whose defaults are the shipped recipe: the stage
# module's ``Config`` but for the parser (the same class, from its lighter config module) and
# the planner (``Recipe``: its ``Config`` keeps the released code's settings).
SCHEMAS = {
    **{stage: f"{module}:Config" for stage, module in STAGES.items()},
    "parser": "ltl_torchrl.train.parser.config:Config",
    "planner": "ltl_torchrl.train.planner.config:Recipe",
    **SECTIONS,
}

# The schemas whose settings depend on the data variant (configs/variant/<name>/).
VARIANT_STAGES = ("data", "parser", "planner")


def stage_module(stage: str) -> ModuleType:
    """The module of ``stage``; an unknown name is a ConfigError."""
    if stage not in STAGES:
        raise ConfigError(f"unknown stage {stage!r}; expected one of {', '.join(STAGES)}")
    return importlib.import_module(STAGES[stage])


def schema(name: str) -> type:
    """The schema dataclass of a stage or a pipeline section (:data:`SCHEMAS`); an unknown
    name is a ConfigError."""
    if name not in SCHEMAS:
        raise ConfigError(f"unknown stage {name!r}; expected one of {', '.join(SCHEMAS)}")
    module, cls = SCHEMAS[name].split(":")
    return getattr(importlib.import_module(module), cls)


def run_stage(stage: str, cfg: DictConfig | dict):
    """Validate ``cfg`` against the stage's schema and run it; returns what the stage returns."""
    module = stage_module(stage)
    return module.run(validate(cfg, schema(stage), stage))


_registered = False


def register_configs() -> None:
    """Store each schema's defaults in Hydra's ConfigStore as ``_<name>`` (once): plain values,
    so Hydra composes them untyped and every key and type is checked once, by
    :func:`run_stage` (an unknown key or a wrong type is one ``error:`` line)."""
    global _registered
    if _registered:
        return
    from hydra.core.config_store import ConfigStore

    store = ConfigStore.instance()
    for name in SCHEMAS:
        node = OmegaConf.to_container(OmegaConf.structured(schema(name)))
        if name in VARIANT_STAGES:  # interpolated: the `variant` choice that follows the node
            node["defaults"] = ["_self_", {f"optional variant/{name}@_here_": "${variant}"}]
        store.store(name=f"_{name}", node=node)
    _registered = True


def compose(config_name: str, overrides: list[str] | tuple[str, ...] = ()) -> dict:
    """``configs/<config_name>.yaml`` with ``overrides``, composed as the command line does and
    resolved (the ``stage`` key included)."""
    from hydra import compose as hydra_compose
    from hydra import initialize_config_dir

    register_configs()
    with initialize_config_dir(str(CONFIG_DIR), version_base=None):
        return OmegaConf.to_container(hydra_compose(config_name, list(overrides)), resolve=True)
