"""What every training stage shares: config validation, run directory, seeding, threads.

Run directories, input files and seeding live in :mod:`ltl_torchrl.runtime` (below every layer,
so evaluation writes its reports without importing ``train``); this module re-exports them
beside the config validation and the ``run_tag`` resolver.
"""

from __future__ import annotations

from dataclasses import is_dataclass
from typing import TypeVar

from omegaconf import DictConfig, OmegaConf
from omegaconf.errors import OmegaConfBaseException

from ltl_torchrl.runtime import (
    PACKAGE_DIR,
    REPO_ROOT,
    ConfigError,
    repo_path,
    require_file,
    run_dir,
    save_config,
    setup,
)

__all__ = [
    "CONFIG_DIR",
    "PACKAGE_DIR",
    "REPO_ROOT",
    "WEAK_TAGS",
    "ConfigError",
    "repo_path",
    "require_file",
    "run_dir",
    "run_tag",
    "save_config",
    "setup",
    "validate",
]

CONFIG_DIR = PACKAGE_DIR / "configs"  # in a checkout, a link to the top-level configs/

T = TypeVar("T")


WEAK_TAGS = {"reinforce": "rl", "iml": "iml"}


def run_tag(method: str, generator: bool | str = False) -> str:
    """Name stem of a parser run: the method, weak ones short and ``-gen`` with the generator
    (``iml``, ``true`` -> ``iml-gen``; ``supervised`` -> ``supervised``)."""
    if method not in WEAK_TAGS:
        return method
    gen = generator if isinstance(generator, bool) else str(generator).lower() == "true"
    return WEAK_TAGS[method] + ("-gen" if gen else "")


OmegaConf.register_new_resolver("run_tag", run_tag, replace=True)


def validate(cfg: DictConfig | dict, schema: type[T], where: str) -> T:
    """Merge ``cfg`` onto the dataclass ``schema``; unknown keys and wrong types raise ConfigError.

    Returns a typed object (the dataclass instance) so stage code reads ``cfg.optim.lr`` with
    the schema's types and defaults.
    """
    assert is_dataclass(schema)
    try:
        merged = OmegaConf.merge(OmegaConf.structured(schema), cfg)
        return OmegaConf.to_object(merged)  # type: ignore[return-value]
    except OmegaConfBaseException as err:
        msg = str(err).splitlines()[0]
        key = getattr(err, "full_key", None)
        raise ConfigError(f"invalid {where} config{f' at {key!r}' if key else ''}: {msg}") from None
