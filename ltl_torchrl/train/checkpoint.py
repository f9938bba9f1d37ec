"""Atomic, checksummed checkpoints and resume, for the training code: a run killed mid-write
never leaves a half-written file, and a file corrupted later is refused instead of loading
changed weights.

The file I/O itself lives in :mod:`ltl_torchrl.runtime` (below every layer, so the models and
the evaluation code use it without importing ``train``); this module re-exports it.
"""

from __future__ import annotations

from ltl_torchrl.runtime import (
    CHECKSUM_KEY,
    CheckpointError,
    load_checkpoint,
    payload_digest,
    save_checkpoint,
    verify_checksum,
)

__all__ = [
    "CHECKSUM_KEY",
    "CheckpointError",
    "load_checkpoint",
    "payload_digest",
    "save_checkpoint",
    "verify_checksum",
]
