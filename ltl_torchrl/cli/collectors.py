"""``python -m ltl_torchrl.collectors --rank R --num-workers W --master-addr A --master-port P``:
one collection node of a ``collector.launcher=submitit_delayed`` run (``docs/scaling.md``),
served by :func:`ltl_torchrl.collectors.factory.run_worker`. ``RANK``, ``MASTER_ADDR`` and
``MASTER_PORT`` are the defaults."""

from __future__ import annotations

import argparse
import os
import sys

from ltl_torchrl.collectors.factory import run_worker


def main(argv: list[str] | None = None) -> None:
    env = os.environ
    p = argparse.ArgumentParser(prog="python -m ltl_torchrl.collectors",
                                description="a collection node of collector.kind=distributed, "
                                            "collector.launcher=submitit_delayed")
    p.add_argument("--rank", type=int, default=env.get("RANK"), required="RANK" not in env,
                   help="1..num-workers (the trainer is rank 0)")
    p.add_argument("--num-workers", type=int, required=True, help="collector.num_workers")
    p.add_argument("--master-addr", default=env.get("MASTER_ADDR"),
                   required="MASTER_ADDR" not in env, help="the trainer's host")
    p.add_argument("--master-port", type=int, default=env.get("MASTER_PORT"),
                   required="MASTER_PORT" not in env, help="collector.tcp_port")
    p.add_argument("--backend", default="gloo", help="collector.dist_backend")
    p.add_argument("--threads", type=int, default=1, help="torch threads of this node")
    args = p.parse_args(argv)
    run_worker(args.rank, args.num_workers, args.master_addr, args.master_port,
               args.backend, args.threads)
    # torchrl's weight-receiver thread stays blocked in a TCPStore read after the shutdown and
    # aborts the interpreter at exit once the trainer is gone: leave without finalizing.
    print(f"[collector node {args.rank}] shut down by the trainer", flush=True)
    sys.stderr.flush()
    os._exit(0)
