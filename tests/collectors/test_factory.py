"""The collector factory builds the TorchRL collector each kind names, and rejects bad kinds."""

import functools
import importlib.util
import os
import subprocess
import sys
from pathlib import Path

import pytest
import torch
from tensordict.nn import TensorDictModule
from torchrl.collectors import Collector, MultiSyncCollector
from torchrl.collectors.distributed import DistributedCollector

from ltl_torchrl.collectors import CollectorConfig, make_collector
from ltl_torchrl.collectors.factory import _seeded_env, free_port
from ltl_torchrl.envs import CraftEnv


def _env():
    return CraftEnv(batch_size=[4], seed=0)


def test_single_collector_yields_batches_of_the_configured_size():
    cfg = CollectorConfig(kind="single", frames_per_batch=32, total_frames=64)
    collector = make_collector(cfg, _env, None)
    assert isinstance(collector, Collector)
    batches = [b for b in collector]
    collector.shutdown()
    assert len(batches) == 2 and all(b.numel() == 32 for b in batches)
    assert batches[0]["window"].shape[-3:] == (8, 5, 5)


def test_multisync_collector_with_two_workers():
    cfg = CollectorConfig(kind="multisync", frames_per_batch=64, total_frames=128, num_workers=2)
    collector = make_collector(cfg, functools.partial(CraftEnv, batch_size=[4], seed=1), None)
    assert isinstance(collector, MultiSyncCollector)
    sizes = [b.numel() for b in collector]
    collector.shutdown()
    assert sum(sizes) == 128


@pytest.mark.parametrize(
    "cfg, message",
    [
        (CollectorConfig(kind="threads"), "collector.kind='threads' is not one of"),
        (CollectorConfig(kind="multisync", num_workers=0), "num_workers must be >= 1"),
        (CollectorConfig(kind="distributed", launcher="slurm"), "launcher='slurm' is not one"),
        (CollectorConfig(kind="distributed", launcher="submitit"), "set collector.loopback=false"),
        (CollectorConfig(kind="distributed", tcp_port=80), "tcp_port must be in"),
        (CollectorConfig(kind="distributed", tcp_port=65535), "tcp_port must be in"),
        (CollectorConfig(kind="distributed", frames_per_batch=33), "multiple of collector.num"),
        (CollectorConfig(kind="distributed", launcher="submitit_delayed"), "needs collector.tcp"),
    ],
)
def test_bad_configs_fail_with_a_clear_message(cfg, message):
    with pytest.raises(ValueError, match=message):
        make_collector(cfg, _env, None)


def test_multi_node_settings_are_accepted_and_a_free_port_is_free():
    CollectorConfig(kind="distributed", launcher="submitit", loopback=False, tcp_port=29500,
                    slurm={"slurm_partition": "cpu", "timeout_min": 60}).check()
    CollectorConfig(kind="distributed", sync=False, frames_per_batch=33).check()  # async: any
    import socket

    with socket.socket() as s:
        s.bind(("127.0.0.1", free_port()))  # would raise if the port were taken


class _Fixed(torch.nn.Module):
    """Every world takes the action of the largest logit: a weight the workers must receive."""

    def __init__(self):
        super().__init__()
        self.logits = torch.nn.Parameter(torch.zeros(5))

    def forward(self, window):
        return self.logits.argmax().expand(window.shape[:-3])


def test_distributed_collector_on_loopback_seeds_workers_and_syncs_weights():
    """torch.distributed (gloo, launcher mp, 127.0.0.1 only) with two worker processes: batches
    of the configured size stacked per worker, worker 0 sees exactly the worlds of a local
    collector seeded alike (the factory's set_seed fix), and new weights reach the workers."""
    cfg = CollectorConfig(kind="distributed", frames_per_batch=32, num_workers=2)
    module = _Fixed()
    policy = TensorDictModule(module, in_keys=["window"], out_keys=["action"])
    env_fn = functools.partial(CraftEnv, batch_size=[4], seed=1)
    collector = make_collector(cfg, env_fn, policy)
    assert isinstance(collector, DistributedCollector)
    assert collector.set_seed(11) == 12  # like MultiSyncCollector: the last worker's seed
    batches = []
    try:
        for i, batch in enumerate(collector):  # endless (total_frames=-1): we stop it
            batches.append(batch.clone())
            if i == 0:
                with torch.no_grad():
                    module.logits[3] = 1.0
                collector.update_policy_weights_()
            if i == 2:
                break
        with pytest.raises(RuntimeError, match="before the first batch"):
            collector.set_seed(0)
    finally:
        collector.shutdown()
    assert [tuple(b.shape) for b in batches] == [(2, 4, 4)] * 3  # [workers, worlds, steps]
    assert (batches[0]["action"] == 0).all()
    assert (batches[1]["action"] == 3).all() and (batches[2]["action"] == 3).all()
    assert not torch.equal(batches[0][0]["window"], batches[0][1]["window"])  # seeds 11, 12

    local = Collector(_seeded_env(env_fn, 11),
                      TensorDictModule(_Fixed(), in_keys=["window"], out_keys=["action"]),
                      frames_per_batch=16, total_frames=16)
    expected = next(iter(local))
    local.shutdown()
    assert torch.equal(batches[0][0]["window"], expected["window"])
    assert torch.equal(batches[0][0]["next", "window"], expected["next", "window"])


@pytest.mark.slow
def test_two_node_recipe_on_loopback_trains_the_planner(tmp_path):
    """The two-node recipe of docs/scaling.md on one machine: the trainer waits for its nodes
    (collector.launcher=submitit_delayed), two `python -m ltl_torchrl.collectors` nodes join it
    over 127.0.0.1, three A2C iterations of 32 frames run, and every node exits cleanly."""
    repo, port = Path(__file__).resolve().parents[2], free_port()
    env = {**os.environ, "OMP_NUM_THREADS": "1", "GLOO_SOCKET_IFNAME": "lo",
           "TP_SOCKET_IFNAME": "lo"}
    nodes = [subprocess.Popen([sys.executable, "-m", "ltl_torchrl.collectors", "--rank", str(r),
                               "--num-workers", "2", "--master-addr", "127.0.0.1",
                               "--master-port", str(port)],
                              cwd=repo, env=env, stdout=subprocess.PIPE,
                              stderr=subprocess.STDOUT, text=True) for r in (1, 2)]
    trainer = [
        sys.executable, "-m", "ltl_torchrl.trainer", "--config-name", "planner",
        f"run.root={tmp_path}", "run.name=nodes", "run.export=", "logger.wandb=false",
        "collector.kind=distributed", "collector.num_workers=2", "loss.kind=a2c",
        "train.epochs=1", "++collector.launcher=submitit_delayed", f"++collector.tcp_port={port}",
        "env.formulas=[F apple]", "env.n_envs=4", "env.max_nodes=8",
        "collector.frames_per_batch=32", "train.total_frames=96", "train.minibatches=1",
        "train.max_minutes=null", "imitation.epochs=0", "dagger.rounds=0",
        "eval.per_class=0", "eval.general=0", "eval.interval=0",
    ]
    try:
        out = subprocess.run(trainer, cwd=repo, env=env, capture_output=True, text=True,
                             timeout=150)
        assert out.returncode == 0, out.stderr[-3000:]
        assert "[planner] it 3 frames 96 " in out.stdout
        for node in nodes:
            assert node.wait(timeout=60) == 0
            assert "shut down by the trainer" in node.stdout.read()
    finally:
        for node in nodes:
            if node.poll() is None:
                node.kill()
                node.wait()


@pytest.mark.skipif(importlib.util.find_spec("ray") is None,
                    reason="Ray is an optional extra (make install-ray)")
def test_ray_collector_trains_the_planner(tmp_path):
    """Planner RL on two Ray actors (collector.kind=ray): three A2C iterations of 32 frames."""
    repo = Path(__file__).resolve().parents[2]
    cmd = [
        sys.executable, "-m", "ltl_torchrl.trainer", "--config-name", "planner",
        f"run.root={tmp_path}", "run.name=ray", "run.export=", "logger.wandb=false",
        "collector.kind=ray", "collector.num_workers=2", "loss.kind=a2c", "train.epochs=1",
        "env.formulas=[F apple]", "env.n_envs=4", "env.max_nodes=8",
        "collector.frames_per_batch=32", "train.total_frames=96", "train.minibatches=1",
        "train.max_minutes=null", "imitation.epochs=0", "dagger.rounds=0",
        "eval.per_class=0", "eval.general=0", "eval.interval=0",
    ]
    out = subprocess.run(cmd, cwd=repo, env={**os.environ, "OMP_NUM_THREADS": "1"},
                         capture_output=True, text=True, timeout=300)
    assert out.returncode == 0, out.stderr[-3000:]
    assert "[planner] it 3 frames 96 " in out.stdout


def test_distributed_collector_starts_no_process_before_its_first_batch():
    collector = make_collector(CollectorConfig(kind="distributed", frames_per_batch=32),
                               _env, None)
    assert collector.set_seed(5) == 6 and not hasattr(collector, "jobs")
    collector.update_policy_weights_()  # nothing to send yet: the nodes start with these
    collector.shutdown()
    with pytest.raises(RuntimeError, match="shut down"):
        next(iter(collector))
