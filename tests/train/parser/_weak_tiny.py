"""The tiny weak-supervision setup the weak-training tests share: N short commands (train =
val, so the question is whether the reward can teach) and a small parser config."""

from ltl_torchrl.data import generate, write_commands
from ltl_torchrl.train.common import REPO_ROOT

PLANNER = REPO_ROOT / "checkpoints" / "planner.pt"
TINY = dict(emb_dim=16, enc_hidden=32, dec_hidden=64, dec_emb=16, attn_dim=32, glove=False,
            dropout=0.0, max_len=12)
TINY_COMMANDS = 12


def write_tiny_commands(d):
    """``d/{train,val,test}.jsonl``: the same 12 shortest of 40 generated commands, 2 demos."""
    ds = generate(num_commands=40, demos=2, seed=1)
    commands = sorted((c for split in ds.splits.values() for c in split),
                      key=lambda c: (len(c.formula), c.id))[:TINY_COMMANDS]
    for split in ("train", "val", "test"):
        write_commands(d / f"{split}.jsonl", commands)
    return d


def cfg(data_dir, out, name, **over):
    """A weak-parser stage config on ``data_dir`` writing to ``out/name``; ``over`` merges one
    level deep."""
    base = {
        "method": "iml", "data": {"dir": str(data_dir)}, "model": TINY,
        "optim": {"epochs": 8, "batch_size": 16, "lr": 1e-2},
        "loss": {"gen_coeff": 0.1},
        "weak": {"planner": str(PLANNER), "samples": 16, "commands": 4, "budget_start": 4,
                 "budget_every": 2},
        "run": {"root": str(out), "name": name, "export": str(out / f"{name}.pt")},
        "logger": {"wandb": False},
    }
    for k, v in over.items():
        base[k] = {**base.get(k, {}), **v} if isinstance(v, dict) else v
    return base
