"""What every training stage shares: config validation, run directory, seeding, threads."""

from __future__ import annotations

import random
from dataclasses import is_dataclass
from pathlib import Path
from typing import Any, TypeVar

import numpy as np
import torch
from omegaconf import DictConfig, OmegaConf
from omegaconf.errors import OmegaConfBaseException

REPO_ROOT = Path(__file__).resolve().parents[2]
CONFIG_DIR = REPO_ROOT / "configs"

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


class ConfigError(ValueError):
    """A config that names an unknown key, has a wrong type, or points at a missing file."""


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


def repo_path(p: str | Path) -> Path:
    """``p`` as an absolute path; relative paths are taken from the repo root."""
    q = Path(p).expanduser()
    return q if q.is_absolute() else REPO_ROOT / q


def require_file(path: str | Path, what: str) -> Path:
    """An input file that must exist before a stage starts (checkpoints, dataset splits)."""
    p = Path(path).expanduser().absolute()
    if not p.is_file():
        raise ConfigError(f"{what} {p} does not exist")
    return p


def setup(seed: int, threads: int = 1) -> None:
    """Seed every generator a stage may touch and pin torch's thread count (1 by default)."""
    torch.set_num_threads(threads)
    random.seed(seed)
    np.random.seed(seed)
    torch.manual_seed(seed)


def run_dir(root: str | Path, name: str) -> Path:
    """The absolute directory of one run; the same command always finds the same directory."""
    d = Path(root).expanduser().absolute() / name
    d.mkdir(parents=True, exist_ok=True)
    return d


def save_config(cfg: Any, directory: Path) -> None:
    """Write the resolved config beside the results (``config.yaml``)."""
    (directory / "config.yaml").write_text(OmegaConf.to_yaml(OmegaConf.structured(cfg)))
