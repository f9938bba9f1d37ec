"""Fault injection: a real training process killed (SIGKILL) after its second epoch and then at
random moments — while it imports, trains, or writes its checkpoint and export — resumes
every time, leaves no temporary file, never touches a released file, and ends with the
weights of a run that was never stopped, bit for bit."""

import hashlib
import os
import random
import signal
import subprocess
import sys
import time

import torch

from ltl_torchrl.data import generate, write_commands
from ltl_torchrl.train.common import REPO_ROOT


def digest_released() -> dict[str, str]:
    return {p.name: hashlib.sha256(p.read_bytes()).hexdigest()
            for p in sorted((REPO_ROOT / "checkpoints").glob("*.pt"))}


def test_random_kills_resume_to_the_uninterrupted_result(tmp_path):
    data = tmp_path / "data"
    data.mkdir()
    ds = generate(num_commands=16, demos=1, seed=0)
    commands = [c for split in ds.splits.values() for c in split]
    for split in ("train", "val", "test"):
        write_commands(data / f"{split}.jsonl", commands)

    def command(name):
        over = [f"data.dir={data}", f"run.root={tmp_path}", f"run.name={name}",
                f"run.export={tmp_path / name}.pt", "optim.epochs=6", "optim.batch_size=4",
                "logger.wandb=false", "model.glove=false", "model.emb_dim=16",
                "model.enc_hidden=32", "model.dec_hidden=64", "model.attn_dim=32"]
        return [sys.executable, "-m", "ltl_torchrl.trainer", "--config-name", "parser", *over]

    env = {**os.environ, "OMP_NUM_THREADS": "1"}
    released = digest_released()
    subprocess.run(command("straight"), check=True, capture_output=True, env=env, cwd=REPO_ROOT)
    rng = random.Random(0)
    last = tmp_path / "killed" / "checkpoint.pt"

    def after_epoch(n: int) -> bool:
        try:
            return torch.load(last, weights_only=False)["epoch"] >= n
        except (FileNotFoundError, EOFError, RuntimeError, KeyError):
            return False

    kills = 0
    for attempt in range(4):  # kill, then start the same command again
        proc = subprocess.Popen(command("killed"), env=env, cwd=REPO_ROOT,
                                stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL)
        if attempt == 0:  # once surely mid-training: right after the second epoch's checkpoint
            deadline = time.monotonic() + 300
            while proc.poll() is None and not after_epoch(2) and time.monotonic() < deadline:
                time.sleep(0.05)
        else:  # then at random moments: importing, training, writing
            time.sleep(rng.uniform(2.0, 9.0))
        if proc.poll() is not None:
            break
        proc.send_signal(signal.SIGKILL)
        proc.wait()
        kills += 1
    subprocess.run(command("killed"), check=True, capture_output=True, env=env, cwd=REPO_ROOT)
    assert kills >= 1
    a = torch.load(tmp_path / "straight.pt", weights_only=True)["state_dict"]
    b = torch.load(tmp_path / "killed.pt", weights_only=True)["state_dict"]
    assert a.keys() == b.keys() and all(torch.equal(a[k], b[k]) for k in a)
    assert not list((tmp_path / "killed").glob(".*.tmp")) and not list(tmp_path.glob(".*.tmp"))
    assert digest_released() == released
