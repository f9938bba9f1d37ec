"""One collector factory for planner and parser training: from one process to many machines.

``kind`` picks TorchRL's collector: ``single`` (:class:`~torchrl.collectors.Collector`, in this
process), ``multisync`` / ``multiasync`` (worker processes on this machine), ``distributed``
(:class:`~torchrl.collectors.distributed.DistributedCollector`, torch.distributed, one node per
worker) and ``ray`` (:class:`~torchrl.collectors.distributed.RayCollector`, optional extra).
On-policy methods (A2C, REINFORCE) want the synchronous kinds: async batches are up to one batch
per worker stale.

``distributed`` goes through :class:`SeededDistributedCollector`, which works around two bugs of
torchrl 0.14.1's ``DistributedCollector``: ``set_seed`` crashes every worker
(``int(instruction.split(b"seeding_"))``) and then waits for an answer no worker gives, and an
endless collector (``total_frames=-1``) yields nothing (``while total_frames < -1``; the same
holds for ``RayCollector``, whose -1 is replaced as well). The
rendezvous port is a free one unless ``collector.tcp_port`` (or ``TCP_PORT``) names it.

Multi-node (``docs/scaling.md``): ``launcher=submitit`` submits one SLURM job per worker
(``collector.slurm`` holds the executor settings); ``launcher=submitit_delayed`` waits for workers
started by hand or by ``srun`` on any machine with ``python -m ltl_torchrl.collectors --rank R
--num-workers W --master-addr HOST --master-port PORT`` (``cli/collectors.py``, served by
:func:`run_worker`).
"""

from __future__ import annotations

import functools
import os
import socket
import sys
from collections.abc import Callable, Sequence
from dataclasses import dataclass, field
from typing import Any

from torchrl.collectors import Collector, MultiAsyncCollector, MultiSyncCollector
from torchrl.collectors.distributed import DistributedCollector

KINDS = ("single", "multisync", "multiasync", "distributed", "ray")
LAUNCHERS = ("mp", "submitit", "submitit_delayed")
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
    launcher: str = "mp"  # distributed: "mp" (local), "submitit" (SLURM), "submitit_delayed"
    dist_backend: str = "gloo"
    tcp_port: int | None = None  # distributed rendezvous port (None: TCP_PORT or a free one)
    loopback: bool = True  # keep distributed traffic on 127.0.0.1 (single-machine runs)
    slurm: dict[str, Any] = field(default_factory=dict)  # launcher=submitit: executor settings
    ray_init: dict[str, Any] = field(default_factory=dict)

    def check(self) -> None:
        """Raise ``ValueError`` on a setting no collector accepts (before any process starts)."""
        if self.kind not in KINDS:
            raise ValueError(f"collector.kind={self.kind!r} is not one of {', '.join(KINDS)}")
        if self.kind != "single" and self.num_workers < 1:
            raise ValueError(f"collector.num_workers must be >= 1, got {self.num_workers}")
        if self.kind == "distributed":
            if self.launcher not in LAUNCHERS:
                raise ValueError(f"collector.launcher={self.launcher!r} is not one of "
                                 f"{', '.join(LAUNCHERS)}")
            if self.loopback and self.launcher == "submitit":
                raise ValueError("collector.launcher=submitit starts workers on other machines: "
                                 "set collector.loopback=false")
            if self.launcher == "submitit_delayed" and self.tcp_port is None:
                raise ValueError("collector.launcher=submitit_delayed needs collector.tcp_port: "
                                 "the workers are told where to connect")
            if self.tcp_port is not None and not 1024 <= self.tcp_port <= 65534:
                raise ValueError(f"collector.tcp_port must be in [1024, 65534], got "
                                 f"{self.tcp_port} (the store listens on tcp_port + 1)")
            if self.sync and self.frames_per_batch % self.num_workers:
                raise ValueError(f"collector.frames_per_batch={self.frames_per_batch} must be a "
                                 f"multiple of collector.num_workers={self.num_workers}")


class CollectorError(RuntimeError):
    """A collector that cannot start: a missing optional extra, a worker dead at start."""


def free_port() -> int:
    """A TCP port nobody listens on now (the OS picks it), below 65535: the distributed
    collector's store takes the next one."""
    while True:
        with socket.socket(socket.AF_INET, socket.SOCK_STREAM) as s:
            s.bind(("", 0))
            port = s.getsockname()[1]
        if port < 65535:
            return port


def _seeded_env(create_env_fn: Callable[[], Any], seed: int):
    env = create_env_fn()
    env.set_seed(seed)
    return env


class SeededDistributedCollector(DistributedCollector):
    """``DistributedCollector`` whose ``set_seed`` works: the workers start at the first batch.

    torchrl 0.14.1 crashes the workers on ``set_seed`` (see the module docstring). Here the
    nodes are launched lazily, at the first iteration (or weight update), with worker ``i``'s env
    seeded ``seed + i``; ``set_seed`` after that raises. ``total_frames=-1`` means endless.
    """

    def __init__(self, create_env_fn, policy=None, **kwargs: Any):
        if kwargs.get("total_frames", -1) < 0:
            kwargs["total_frames"] = sys.maxsize
        self._pending = (list(create_env_fn), policy, kwargs)
        self._seed: int | None = None
        self._started = False
        self._shutdown = False

    def _start(self) -> None:
        if self._started:
            return
        if self._shutdown:
            raise RuntimeError("the collector was shut down")
        envs, policy, kwargs = self._pending
        if self._seed is not None:
            envs = [functools.partial(_seeded_env, fn, self._seed + i)
                    for i, fn in enumerate(envs)]
        self._started = True
        super().__init__(envs, policy, **kwargs)

    def set_seed(self, seed: int, static_seed: bool = False) -> int:
        if self._started:
            raise RuntimeError("SeededDistributedCollector.set_seed must come before the first "
                               "batch (torchrl 0.14.1 cannot reseed running nodes)")
        self._seed = seed
        return seed + len(self._pending[0]) - 1

    def iterator(self):
        self._start()
        yield from super().iterator()

    def update_policy_weights_(self, *args, **kwargs):
        if not self._started:  # the nodes will start with the current weights
            return None
        return super().update_policy_weights_(*args, **kwargs)

    def shutdown(self, timeout: float | None = None) -> None:
        if self._started and hasattr(self, "_store"):
            super().shutdown(timeout)
            return
        self._shutdown = True  # never started, or the launch failed before the rendezvous
        for job in getattr(self, "jobs", []):
            if callable(getattr(job, "terminate", None)):
                job.terminate()


def make_collector(
    cfg: CollectorConfig,
    create_env_fn: Callable[[], Any] | Sequence[Callable[[], Any]],
    policy: Callable,
    **kwargs: Any,
):
    """Build the TorchRL collector ``cfg.kind`` names; ``kwargs`` go to it unchanged.

    ``create_env_fn`` is one constructor (or, for ``single``, an env) or one per worker. It
    must be picklable (a top-level function or ``functools.partial``) for every kind but
    ``single``: worker processes are started with ``spawn`` and build their envs themselves.
    """
    cfg.check()
    if isinstance(create_env_fn, Sequence):
        if cfg.kind == "single" or len(create_env_fn) != cfg.num_workers:
            raise ValueError(f"{len(create_env_fn)} env constructors for collector.kind="
                             f"{cfg.kind} with num_workers={cfg.num_workers}")
        env_fns = list(create_env_fn)
    else:
        env_fns = [create_env_fn] * cfg.num_workers
    common = dict(
        frames_per_batch=cfg.frames_per_batch,
        total_frames=cfg.total_frames,
        **kwargs,
    )
    if cfg.kind == "single":
        return Collector(create_env_fn, policy, device=cfg.device, **common)
    if cfg.kind in ("multisync", "multiasync"):
        cls = MultiSyncCollector if cfg.kind == "multisync" else MultiAsyncCollector
        try:
            return cls(env_fns, policy, device=cfg.device, **common)
        except Exception as err:  # torchrl re-raises a worker's error, its traceback inside
            first = next((ln for ln in str(err).splitlines() if ln.strip()), repr(err))
            raise CollectorError(f"collector.kind={cfg.kind}: a worker failed to start: "
                                 f"{type(err).__name__}: {first.strip()}") from err
    if cfg.loopback:
        for key, value in LOOPBACK.items():
            os.environ.setdefault(key, value)
    if cfg.kind == "distributed":
        tcp_port = cfg.tcp_port or os.environ.get("TCP_PORT") or free_port()
        return SeededDistributedCollector(
            env_fns,
            policy,
            collector_class=Collector,
            sync=cfg.sync,
            launcher=cfg.launcher,
            backend=cfg.dist_backend,
            tcp_port=int(tcp_port),
            slurm_kwargs=cfg.slurm or None,
            device=cfg.device,
            **common,
        )
    try:
        import ray  # noqa: F401
        from torchrl.collectors.distributed import RayCollector
    except ImportError as err:
        raise CollectorError("collector.kind=ray needs Ray, an optional extra: make install-ray "
                             "(pip install -e '.[ray]')") from err
    ray_init = {"include_dashboard": False, **cfg.ray_init}
    if cfg.loopback:
        ray_init.setdefault("_node_ip_address", "127.0.0.1")
    if common["total_frames"] < 0:  # RayCollector, too, yields nothing for total_frames=-1
        common["total_frames"] = sys.maxsize
    return RayCollector(
        env_fns,
        policy,
        collector_class=Collector,
        sync=cfg.sync,
        ray_init_config=ray_init,
        **common,
    )


def run_worker(rank: int, num_workers: int, master_addr: str, master_port: int,
               backend: str = "gloo", threads: int = 1) -> None:
    """Serve as collection node ``rank`` (1..num_workers) of a ``launcher=submitit_delayed``
    run whose trainer listens on ``master_addr:master_port``; returns when the trainer shuts the
    collector down. Env and policy come from the trainer: only this package must be importable.
    """
    import torch
    from torchrl.collectors.distributed.generic import _distributed_init_delayed

    if not 1 <= rank <= num_workers:
        raise ValueError(f"--rank must be in [1, {num_workers}] (rank 0 is the trainer)")
    torch.set_num_threads(threads)
    _distributed_init_delayed(rank, backend, master_addr, int(master_port), num_workers + 1)
