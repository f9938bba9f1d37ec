"""Planner files: :func:`save_planner` writes a planner's architecture and weights (atomic, with
a checksum), :func:`load_planner` rebuilds the planner, refusing another architecture.
"""

from __future__ import annotations

from collections.abc import Mapping
from pathlib import Path
from typing import Any

import torch

from ltl_torchrl.models.planner import CompositionalPlanner
from ltl_torchrl.models.planner_arch import PlannerConfig, check_architecture
from ltl_torchrl.runtime import save_checkpoint, verify_checksum


def save_planner(net: CompositionalPlanner, path: str | Path, **extra: Any) -> None:
    """Write ``{"planner_config", "state_dict", **extra}`` to ``path`` (``save_checkpoint``:
    atomic, with a checksum)."""
    save_checkpoint(path, {"planner_config": net.config.to_dict(), "state_dict": net.state_dict(),
                           **extra})


def load_planner(path: str | Path, map_location: torch.device | str | None = "cpu",
                 expected: PlannerConfig | Mapping[str, Any] | None = None
                 ) -> CompositionalPlanner:
    """Rebuild a planner from :func:`save_planner`'s file.

    Args:
        expected: if given, the architecture the caller needs; a different stored one raises.

    Raises:
        ValueError: the file has no ``planner_config`` or its architecture differs from
            ``expected``.
        CheckpointError: the file's contents differ from its stored checksum (corrupted).
    """
    ckpt = verify_checksum(torch.load(path, map_location=map_location, weights_only=True), path)
    if not isinstance(ckpt, Mapping) or "planner_config" not in ckpt:
        raise ValueError(f"{path} is not a planner checkpoint (no 'planner_config' entry)")
    config = PlannerConfig.from_dict(ckpt["planner_config"])
    if expected is not None:
        if not isinstance(expected, PlannerConfig):
            expected = PlannerConfig.from_dict(expected)
        check_architecture(config, expected)
    net = CompositionalPlanner(config, device=map_location)
    net.load_state_dict(ckpt["state_dict"])
    return net
