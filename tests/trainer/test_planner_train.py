"""Planner A2C training: it learns an easy task, resumes exactly where it stopped (also after a
SIGKILL), refuses a checkpoint of another architecture, and runs with two collector workers."""

import os
import signal
import subprocess
import sys
import time
from pathlib import Path

import pytest
import torch

from ltl_torchrl.ltl import parse
from ltl_torchrl.models import CompositionalPlanner
from ltl_torchrl.trainer.checkpoint import CheckpointError, load_checkpoint
from ltl_torchrl.trainer.common import ConfigError
from ltl_torchrl.trainer.planner import Config, run
from ltl_torchrl.trainer.planner_utils import (
    EnvConfig,
    EvalItem,
    TrainingFormulas,
    draw_feasible_maps,
    is_heldout,
    run_episodes,
    uniform_policy,
)

REPO = Path(__file__).resolve().parents[2]


def tiny(root, name="tiny", iterations=2, n_envs=4, steps=4, **overrides) -> Config:
    """A few-second config: one formula, tiny batches, no held-out sets, CSV logging only."""
    cfg = Config()
    cfg.env.formulas = ["F apple"]
    cfg.env.n_envs = n_envs
    cfg.env.max_nodes = 8
    cfg.collector.frames_per_batch = n_envs * steps
    cfg.train.total_frames = n_envs * steps * iterations
    cfg.eval.per_class = cfg.eval.general = cfg.eval.interval = 0
    cfg.logger.wandb = False
    cfg.run.root, cfg.run.name, cfg.run.checkpoint_interval = str(root), name, 1
    for key, value in overrides.items():
        group, field = key.split(".")
        setattr(getattr(cfg, group), field, value)
    return cfg


def greedy_success(state_dict, items, config=None):
    net = CompositionalPlanner(config)
    net.load_state_dict(state_dict)
    return sum(run_episodes(net, items)[0]) / len(items)


def test_training_learns_an_easy_task_a_random_policy_does_not_solve(tmp_path):
    """``F tree`` (stand next to the tree): greedy success after ~100 small updates is far above
    the initial planner's and the uniform random policy's on the same 64 feasible maps."""
    torch.manual_seed(0)
    maps = draw_feasible_maps([parse("F tree")] * 64, torch.Generator().manual_seed(1))
    items = [EvalItem("F tree", "guarantee", m) for m, _ in filter(None, maps)]
    cfg = tiny(tmp_path, iterations=100, n_envs=16, steps=8, **{
        "env.formulas": ["F tree"], "optim.name": "adam", "optim.lr": 1e-2,
        "loss.entropy_coeff": 0.01, "loss.normalize_advantage": True, "loss.bptt": False,
        "run.checkpoint_interval": 1000})
    random_rate = sum(run_episodes(uniform_policy(CompositionalPlanner().config), items,
                                   greedy=False, seed=0)[0]) / len(items)
    initial = greedy_success(CompositionalPlanner().state_dict(), items)
    summary = run(cfg)
    trained = greedy_success(load_checkpoint(tmp_path / "tiny" / "checkpoint.pt")["state_dict"],
                             items)
    assert summary["iteration"] == 100
    assert trained >= 0.7 and trained > random_rate + 0.25 and trained > initial + 0.25, (
        trained, random_rate, initial)


def test_resume_continues_counters_weights_and_logs(tmp_path):
    first = run(tiny(tmp_path, iterations=3))
    ckpt = load_checkpoint(tmp_path / "tiny" / "checkpoint.pt", kind="planner")
    assert first["iteration"] == 3 and ckpt["progress"]["iteration"] == 3
    assert ckpt["progress"]["frames"] == 3 * 16
    steps_before = ckpt["optimizer"]["state"][0]["step"]
    second = run(tiny(tmp_path, iterations=6))  # the same run, a larger budget
    ckpt2 = load_checkpoint(tmp_path / "tiny" / "checkpoint.pt", kind="planner")
    assert second["iteration"] == 6 and second["frames"] == 6 * 16
    assert ckpt2["optimizer"]["state"][0]["step"] == steps_before + 3  # the optimizer resumed
    assert ckpt2["progress"]["elapsed"] >= ckpt["progress"]["elapsed"]
    csv = tmp_path / "tiny" / "csv" / "tiny" / "scalars" / "train" / "iteration.csv"
    logged = [float(line.split(",")[1]) for line in csv.read_text().split()]
    assert logged == [1, 2, 3, 4, 5, 6]
    # a finished run started again does not train further
    assert run(tiny(tmp_path, iterations=6))["iteration"] == 6


def test_resume_false_starts_over(tmp_path):
    run(tiny(tmp_path, iterations=2))
    again = run(tiny(tmp_path, iterations=1, **{"run.resume": False}))
    assert again["iteration"] == 1


def test_checkpoint_of_another_architecture_fails_clearly(tmp_path):
    run(tiny(tmp_path, iterations=1, **{"model.rnn_hidden": 16}))
    with pytest.raises(CheckpointError, match="another architecture.*rnn_hidden"):
        run(tiny(tmp_path, iterations=2, **{"model.rnn_hidden": 32}))


def test_bad_configs_fail_before_training(tmp_path):
    with pytest.raises(ConfigError, match="multiple of"):
        run(tiny(tmp_path, **{"collector.frames_per_batch": 15}))
    with pytest.raises(ConfigError, match="on-policy"):
        run(tiny(tmp_path, **{"collector.kind": "multiasync"}))


def test_training_sampler_never_draws_a_heldout_formula():
    import random

    sampler = TrainingFormulas(EnvConfig(heldout_fraction=0.3, feasible_only=False))
    rng = random.Random(0)
    draws = [sampler(rng) for _ in range(300)]
    assert not any(is_heldout(f, 0.3) for f in draws)
    assert len({str(f) for f in draws}) > 100
    plain = [sampler.draw(rng) for _ in range(300)]
    assert 0.15 < sum(is_heldout(f, 0.3) for f in plain) / 300 < 0.45  # the partition is real


def test_multisync_collector_with_two_workers(tmp_path):
    cfg = tiny(tmp_path, iterations=2, **{"collector.kind": "multisync",
                                           "collector.num_workers": 2})
    cfg.collector.frames_per_batch = 2 * 4 * 4  # two workers x 4 envs x 4 steps
    cfg.train.total_frames = 2 * 32
    summary = run(cfg)
    assert summary["iteration"] == 2 and summary["frames"] == 2 * 32


def _command(root: Path, iterations: int) -> list[str]:
    n, t = 4, 4
    return [
        sys.executable, "-m", "ltl_torchrl.trainer", "--config-name", "planner",
        f"run.root={root}", "run.name=killed", "run.checkpoint_interval=1", "run.export=",
        "env.formulas=[F apple]", f"env.n_envs={n}", "env.max_nodes=8",
        f"collector.frames_per_batch={n * t}", f"train.total_frames={n * t * iterations}",
        "eval.per_class=0", "eval.general=0", "eval.interval=0", "logger.wandb=false",
    ]


def test_sigkill_mid_run_then_the_same_command_continues(tmp_path):
    env = {**os.environ, "OMP_NUM_THREADS": "1"}
    iterations = 60
    cmd = _command(tmp_path, iterations)
    ckpt = tmp_path / "killed" / "checkpoint.pt"
    proc = subprocess.Popen(cmd, cwd=REPO, env=env, stdout=subprocess.PIPE,
                            stderr=subprocess.STDOUT, text=True)
    try:
        deadline = time.time() + 120
        reached = 0
        while time.time() < deadline and reached < 3:
            time.sleep(0.2)
            if ckpt.is_file():
                reached = load_checkpoint(ckpt)["progress"]["iteration"]  # atomic: never torn
            assert proc.poll() is None, proc.stdout.read()[-2000:]
        assert reached >= 3, "the run made no checkpoint in time"
    finally:
        proc.send_signal(signal.SIGKILL)
        proc.wait()
    killed_at = load_checkpoint(ckpt)["progress"]["iteration"]
    assert 3 <= killed_at < iterations
    out = subprocess.run(cmd, cwd=REPO, env=env, capture_output=True, text=True, timeout=180)
    assert out.returncode == 0, out.stderr[-2000:]
    assert f"resumed from {ckpt} at iteration {killed_at}" in out.stdout
    assert f"[planner] it {killed_at + 1} " in out.stdout
    assert f"[planner] it {killed_at} " not in out.stdout
    assert load_checkpoint(ckpt)["progress"]["iteration"] == iterations


def test_cli_reports_a_mismatched_checkpoint_in_one_line(tmp_path):
    run(tiny(tmp_path, iterations=1, **{"model.rnn_hidden": 16}))
    cmd = _command(tmp_path, 2)
    cmd = [c.replace("run.name=killed", "run.name=tiny") for c in cmd]
    out = subprocess.run(cmd, cwd=REPO, env={**os.environ, "OMP_NUM_THREADS": "1"},
                         capture_output=True, text=True, timeout=180)
    assert out.returncode == 2
    errors = [line for line in out.stderr.splitlines() if line.startswith("error:")]
    assert len(errors) == 1 and "another architecture" in errors[0], out.stderr[-2000:]
