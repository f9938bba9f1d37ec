"""What every layer of a run may need, below all of them (it imports no other ``ltl_torchrl``
module): checkpoint files, run directories and seeding.

Checkpoints. Atomic, checksummed writes, and loads that refuse a corrupted file instead of
loading changed weights; the models (``load_parser``, ``load_planner``, ``save_planner``) and the
evaluation code use them without importing ``train``, and ``ltl_torchrl.train.checkpoint``
re-exports them for the training code. :func:`save_checkpoint` stores the sha256 of the
payload's contents under ``"sha256"``; :func:`load_checkpoint` (and ``load_parser`` /
``load_planner``, through :func:`verify_checksum`) recomputes it. Files saved before checksums
existed (the released ``checkpoints/``) have none and load as before.

Runs. :func:`repo_path`, :func:`require_file`, :func:`run_dir`, :func:`save_config` and
:func:`setup` are what a training stage or a pipeline step (the eval and report of
:mod:`ltl_torchrl.eval.report`) does before it starts; ``ltl_torchrl.train.common``
re-exports them beside the config validation.
"""

from __future__ import annotations

import fcntl
import hashlib
import os
import pickle
import random
import tempfile
import zipfile
from collections.abc import Mapping
from pathlib import Path
from typing import Any

import numpy as np
import torch
from omegaconf import OmegaConf
from tensordict import TensorDictBase

__all__ = [
    "CHECKSUM_KEY",
    "PACKAGE_DIR",
    "REPO_ROOT",
    "CheckpointError",
    "ConfigError",
    "load_checkpoint",
    "payload_digest",
    "repo_path",
    "require_file",
    "run_dir",
    "save_checkpoint",
    "save_config",
    "setup",
    "verify_checksum",
]

PACKAGE_DIR = Path(__file__).resolve().parent
# Relative paths in configs (data/, runs/, checkpoints/) are taken from the source checkout when
# the package runs from one (an editable install), else from the working directory (a wheel).
REPO_ROOT = (PACKAGE_DIR.parent if (PACKAGE_DIR.parent / "pyproject.toml").is_file()
             else Path.cwd())

# ------------------------------------------------------------------------------ checkpoints
#: The payload entry holding :func:`payload_digest`.
CHECKSUM_KEY = "sha256"
_LOCKS: dict[Path, int] = {}  # run directories this process holds (see run_dir)
_SCALARS = (type(None), bool, int, float, complex, str, bytes)


class CheckpointError(RuntimeError):
    """A checkpoint file that is missing, unreadable, or of another kind or configuration."""


def payload_digest(payload: Mapping[str, Any]) -> str:
    """The sha256 (hex) of ``payload``'s contents, its own ``"sha256"`` entry left out: tensors
    by dtype, shape and bytes, containers item by item (sets in a fixed order), other objects
    by their pickle. Equal for a payload and what ``torch.load`` makes of it in any process."""
    h = hashlib.sha256()
    _feed(h, {k: v for k, v in payload.items() if k != CHECKSUM_KEY})
    return h.hexdigest()


def _feed(h, x) -> None:
    """Add one value to the running hash ``h`` (with its kind, so ``[1]`` is not ``(1,)``)."""
    if isinstance(x, torch.Tensor):
        t = x.detach().cpu().contiguous()
        h.update(f"tensor {t.dtype} {list(t.shape)};".encode())
        h.update(t.reshape(-1).view(torch.uint8).numpy().data)
    elif isinstance(x, TensorDictBase):
        h.update(f"tensordict {list(x.batch_size)};".encode())
        _feed(h, x.to_dict())
    elif isinstance(x, Mapping):
        h.update(f"{type(x).__name__} {len(x)};".encode())
        for k, v in x.items():
            _feed(h, k)
            _feed(h, v)
    elif isinstance(x, list | tuple):
        if all(type(v) in _SCALARS for v in x):  # fast path: long lists of numbers or names
            h.update(f"{type(x).__name__} {x!r};".encode())
        else:
            h.update(f"{type(x).__name__} {len(x)};".encode())
            for v in x:
                _feed(h, v)
    elif isinstance(x, set | frozenset):  # iteration order varies between processes
        parts = []
        for v in x:
            part = hashlib.sha256()
            _feed(part, v)
            parts.append(part.hexdigest())
        h.update(f"{type(x).__name__} {sorted(parts)};".encode())
    elif type(x) in _SCALARS:
        h.update(f"{type(x).__name__} {x!r};".encode())
    else:
        h.update(pickle.dumps(x, protocol=4))


def verify_checksum(payload: Any, path: str | os.PathLike) -> Any:
    """``payload`` (loaded from ``path``) without its ``"sha256"`` entry, once that entry is
    checked; a payload without one (saved before checksums) passes unchanged.

    Raises:
        CheckpointError: the contents differ from the checksum stored when the file was saved.
    """
    if not isinstance(payload, dict) or CHECKSUM_KEY not in payload:
        return payload
    if payload_digest(payload) != payload[CHECKSUM_KEY]:
        raise CheckpointError(
            f"checkpoint {path} is corrupted: its contents do not match the sha256 checksum "
            "stored when it was saved (copy it again, or retrain)"
        )
    return {k: v for k, v in payload.items() if k != CHECKSUM_KEY}


def save_checkpoint(path: str | os.PathLike, payload: dict[str, Any]) -> Path:
    """Write ``payload`` and its checksum (``"sha256"``: :func:`payload_digest`) with
    ``torch.save`` to a temporary file beside ``path``, then rename.

    ``os.replace`` is atomic on POSIX, so readers see the old file or the new one, never a torn
    write.
    """
    path = Path(path)
    payload = {**payload, CHECKSUM_KEY: payload_digest(payload)}
    path.parent.mkdir(parents=True, exist_ok=True)
    fd, tmp = tempfile.mkstemp(prefix=f".{path.name}.", suffix=".tmp", dir=path.parent)
    try:
        umask = os.umask(0)
        os.umask(umask)
        os.fchmod(fd, 0o666 & ~umask)  # what open() would give, not mkstemp's 0600
        with os.fdopen(fd, "wb") as fh:
            torch.save(payload, fh)
            fh.flush()
            os.fsync(fh.fileno())
        os.replace(tmp, path)
    except BaseException:
        Path(tmp).unlink(missing_ok=True)
        raise
    return path


def load_checkpoint(
    path: str | os.PathLike, kind: str | None = None, map_location: str | torch.device = "cpu"
) -> dict[str, Any]:
    """Load a checkpoint written by :func:`save_checkpoint`, its checksum verified (when it has
    one); ``kind`` checks ``payload["kind"]``."""
    path = Path(path)
    if not path.is_file():
        raise CheckpointError(f"checkpoint {path} does not exist")
    try:
        payload = torch.load(path, map_location=map_location, weights_only=False)
    except (pickle.UnpicklingError, zipfile.BadZipFile, EOFError, RuntimeError, OSError) as err:
        raise CheckpointError(f"checkpoint {path} is not a readable torch file ({err})") from err
    if not isinstance(payload, dict):
        raise CheckpointError(f"checkpoint {path} holds a {type(payload).__name__}, not a dict")
    payload = verify_checksum(payload, path)
    if kind is not None and payload.get("kind") != kind:
        raise CheckpointError(
            f"checkpoint {path} is a {payload.get('kind')!r} checkpoint, expected {kind!r}"
        )
    return payload


# ------------------------------------------------------------------------------ runs
class ConfigError(ValueError):
    """A config that names an unknown key, has a wrong type, or points at a missing file."""


def repo_path(p: str | Path) -> Path:
    """``p`` as an absolute path; relative paths are taken from ``REPO_ROOT``."""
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
    """The absolute directory of one run; the same command always finds the same directory.

    The process takes the directory's lock (``.lock``, released when it exits, killed
    included): a second process writing into it would interleave logs and resume from the
    other's weights, so it gets a :class:`ConfigError` instead. With the lock held, leftover
    temporary files of a killed writer (``.*.tmp``) are removed.
    """
    d = Path(root).expanduser().absolute() / name
    d.mkdir(parents=True, exist_ok=True)
    if d not in _LOCKS:
        fd = os.open(d / ".lock", os.O_RDWR | os.O_CREAT, 0o644)
        try:
            fcntl.flock(fd, fcntl.LOCK_EX | fcntl.LOCK_NB)
        except BlockingIOError:
            holder = os.pread(fd, 32, 0).decode(errors="replace").strip() or "?"
            os.close(fd)
            raise ConfigError(f"run directory {d} is in use by another process (pid "
                              f"{holder}): wait for it to end or use another run.name") from None
        os.ftruncate(fd, 0)
        os.pwrite(fd, str(os.getpid()).encode(), 0)
        _LOCKS[d] = fd
        for leftover in d.glob(".*.tmp"):
            leftover.unlink(missing_ok=True)
    return d


def save_config(cfg: Any, directory: Path) -> None:
    """Write the resolved config beside the results (``config.yaml``)."""
    (directory / "config.yaml").write_text(OmegaConf.to_yaml(OmegaConf.structured(cfg)))
