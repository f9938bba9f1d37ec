"""One collector factory for planner and parser training: from one process to many machines.

``kind`` picks TorchRL's collector: ``single`` (:class:`~torchrl.collectors.Collector`, in this
process), ``multisync`` / ``multiasync`` (worker processes on this machine), ``distributed``
(:class:`~torchrl.collectors.distributed.DistributedCollector`, torch.distributed, one node per
worker) and ``ray`` (:class:`~torchrl.collectors.distributed.RayCollector`, optional extra).
On-policy methods (A2C, REINFORCE) want the synchronous kinds: async batches are up to one batch
per worker stale.
"""

from __future__ import annotations

import os
from collections.abc import Callable
from dataclasses import dataclass, field
from typing import Any

from torchrl.collectors import Collector, MultiAsyncCollector, MultiSyncCollector

KINDS = ("single", "multisync", "multiasync", "distributed", "ray")
LOOPBACK = {
    "MASTER_ADDR": "127.0.0.1",
    "GLOO_SOCKET_IFNAME": "lo",
    "TP_SOCKET_IFNAME": "lo",
    "RAY_USAGE_STATS_ENABLED": "0",
}


@dataclass
class CollectorConfig:
    """What every training stage says about collection (the ``collector`` config group)."""

    kind: str = "single"
    frames_per_batch: int = 2048  # frames per batch over all workers
    total_frames: int = -1  # -1: endless; the trainer stops by its own budget
    num_workers: int = 2  # worker processes / nodes (all kinds but ``single``)
    device: str = "cpu"
    sync: bool = True  # distributed and ray: synchronous gathering
    launcher: str = "mp"  # distributed: "mp" (local processes) or "submitit" (SLURM)
    dist_backend: str = "gloo"
    tcp_port: int | None = None
    loopback: bool = True  # keep distributed traffic on 127.0.0.1 (single-machine runs)
    ray_init: dict[str, Any] = field(default_factory=dict)


def make_collector(
    cfg: CollectorConfig,
    create_env_fn: Callable[[], Any],
    policy: Callable,
    **kwargs: Any,
):
    """Build the TorchRL collector ``cfg.kind`` names; ``kwargs`` go to it unchanged.

    ``create_env_fn`` must be picklable (a top-level function or ``functools.partial``) for
    every kind but ``single``: worker processes are started with ``spawn``.
    """
    if cfg.kind not in KINDS:
        raise ValueError(f"collector.kind={cfg.kind!r} is not one of {', '.join(KINDS)}")
    common = dict(
        frames_per_batch=cfg.frames_per_batch,
        total_frames=cfg.total_frames,
        **kwargs,
    )
    if cfg.kind == "single":
        return Collector(create_env_fn, policy, device=cfg.device, **common)
    if cfg.num_workers < 1:
        raise ValueError(f"collector.num_workers must be >= 1, got {cfg.num_workers}")
    if cfg.kind in ("multisync", "multiasync"):
        cls = MultiSyncCollector if cfg.kind == "multisync" else MultiAsyncCollector
        return cls([create_env_fn] * cfg.num_workers, policy, device=cfg.device, **common)
    if cfg.loopback:
        for key, value in LOOPBACK.items():
            os.environ.setdefault(key, value)
    if cfg.kind == "distributed":
        from torchrl.collectors.distributed import DistributedCollector

        return DistributedCollector(
            [create_env_fn] * cfg.num_workers,
            policy,
            collector_class=Collector,
            sync=cfg.sync,
            launcher=cfg.launcher,
            backend=cfg.dist_backend,
            tcp_port=cfg.tcp_port,
            device=cfg.device,
            **common,
        )
    try:
        import ray  # noqa: F401
        from torchrl.collectors.distributed import RayCollector
    except ImportError as err:
        raise ImportError(
            "collector.kind=ray needs the 'ray' extra: pip install -e '.[ray]'"
        ) from err
    ray_init = {"include_dashboard": False, **cfg.ray_init}
    if cfg.loopback:
        ray_init.setdefault("_node_ip_address", "127.0.0.1")
    return RayCollector(
        [create_env_fn] * cfg.num_workers,
        policy,
        collector_class=Collector,
        sync=cfg.sync,
        ray_init_config=ray_init,
        **common,
    )
