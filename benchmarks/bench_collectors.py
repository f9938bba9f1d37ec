"""Collection throughput per collector kind, as ratios against ``single``, in one run.

Two loops that collect: weak parser exploration (``ParseEnv`` batches of 64 training commands
× 16 sampled formulas from an untrained parser, rewarded by the rational demonstrator; frames
are formulas) and planner RL (``CraftTaskEnv`` with 32 worlds per worker stepped by the
released planner's A2C policy; frames are env steps). Each kind is timed over ``--batches``
batches after one warm-up batch (worker start-up excluded); weights are sent after every batch,
as the trainers do. ``multisync`` with 1, 2 and 4 workers; on a 2-core machine 4 workers
oversubscribe the cores, so the ratios say how much process parallelism this machine has, not
what a larger one gains (there each worker is one more core until the trainer's update
dominates).

    OMP_NUM_THREADS=1 .venv/bin/python benchmarks/bench_collectors.py [--batches 6]
"""

from __future__ import annotations

import argparse
import functools
import time
import warnings
from pathlib import Path

import torch

from ltl_torchrl.collectors import CollectorConfig, make_collector
from ltl_torchrl.data import load_commands
from ltl_torchrl.data.demonstrators import RationalScorer
from ltl_torchrl.envs.parse_env import FormulaRewards, worker_parse_env
from ltl_torchrl.losses.a2c import A2CConfig, PlannerA2C
from ltl_torchrl.models import Parser, ParserConfig, WordVocab, load_planner, make_parser_actor
from ltl_torchrl.models.planner_modules import make_planner_actor_critic
from ltl_torchrl.models.sampling import ScheduledActor
from ltl_torchrl.train.planner.utils import EnvConfig, env_factory

ROOT = Path(__file__).resolve().parents[1]
COMMANDS, SAMPLES, WORLDS = 64, 16, 32


def parse_setup(data: str, workers: int):
    """Env constructors (one per worker, each its share of the commands) and the sampler."""
    commands = load_commands(data)[:256]
    parser = Parser(WordVocab.build(c.sentence for c in commands),
                    ParserConfig(enc_hidden=64, dec_hidden=128, attn_dim=64, glove=False))
    rewards = FormulaRewards([[d.trace for d in c.demos] for c in commands],
                             RationalScorer([c.demos for c in commands]), early_factor=0.01)
    ids = [parser.words.encode(c.sentence) for c in commands]
    envs = [functools.partial(worker_parse_env, i, ids, rewards, vocab=parser.formulas, max_len=20,
                              batch_size=[COMMANDS // workers, SAMPLES],
                              commands=range(i, len(ids), workers)) for i in range(workers)]
    sampler = ScheduledActor(make_parser_actor(parser, 20, return_log_prob=False), 0.15, 11)
    return envs, sampler, COMMANDS * SAMPLES


def planner_setup(planner: str, workers: int):
    net = load_planner(planner)
    env = EnvConfig(n_envs=WORLDS, horizon=20)
    a2c = PlannerA2C(make_planner_actor_critic(net, max_nodes=env.max_nodes), A2CConfig())
    return [env_factory(env, net.config)] * workers, a2c.collector_policy(), WORLDS * workers * 20


def rate(setup, kind: str, workers: int, batches: int) -> float:
    """Frames per second of ``batches`` batches (after one warm-up batch)."""
    envs, policy, frames = setup(workers)
    cfg = CollectorConfig(kind=kind, num_workers=workers, frames_per_batch=frames)
    with warnings.catch_warnings():
        warnings.filterwarnings("ignore", message="The env passed to Collector is missing")
        collector = make_collector(cfg, envs[0] if kind == "single" else envs, policy)
    try:
        it = iter(collector)
        next(it)
        start = time.perf_counter()
        for _ in range(batches):
            batch = next(it)
            if kind != "single":
                collector.update_policy_weights_()
        elapsed = time.perf_counter() - start
    finally:
        collector.shutdown()
    assert batch.numel() == frames, (batch.shape, frames)
    return batches * frames / elapsed


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--data", default=str(ROOT / "data/machine/train.jsonl"))
    ap.add_argument("--planner", default=str(ROOT / "checkpoints/planner.pt"))
    ap.add_argument("--batches", type=int, default=6)
    ap.add_argument("--workers", type=int, nargs="+", default=[1, 2, 4])
    args = ap.parse_args()
    torch.set_num_threads(1)
    loops = {"weak parser exploration (formulas/s)": functools.partial(parse_setup, args.data),
             "planner RL (env steps/s)": functools.partial(planner_setup, args.planner)}
    for name, setup in loops.items():
        torch.manual_seed(0)
        base = rate(setup, "single", 1, args.batches)
        print(f"{name}\n  single        {base:9.1f}   1.00x")
        for w in args.workers:
            r = rate(setup, "multisync", w, args.batches)
            print(f"  multisync x{w}  {r:9.1f}   {r / base:4.2f}x", flush=True)


if __name__ == "__main__":
    main()
