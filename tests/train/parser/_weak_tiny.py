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


def write_joined_commands(d, commands, n, seed=0, demos=2):
    """``d/val.jsonl``: ``n`` commands "A and B" / "A or B" joined from two of ``commands``
    (single-clause ones), meaning ``(z_A) & (z_B)`` / ``(z_A) | (z_B)``, with ``demos`` oracle
    demonstrations each: long commands that only the short ones' meanings explain."""
    import random

    import torch

    from ltl_torchrl.data import Command, Demo
    from ltl_torchrl.data.oracle import solve_batch
    from ltl_torchrl.envs.layout import sample_layout
    from ltl_torchrl.envs.maps import layout_to_maps
    from ltl_torchrl.ltl import Formula, accepts, ground
    from ltl_torchrl.ltl.symbols import BASE_ATOMS

    rng, gen = random.Random(seed), torch.Generator().manual_seed(seed)
    out, seen = [], set()
    while len(out) < n:
        a, b = rng.sample(commands, 2)
        op = rng.choice("&|")
        sentence = f"{a.sentence} {'and' if op == '&' else 'or'} {b.sentence}"
        formula = Formula(op, (a.parsed, b.parsed))
        if sentence in seen:
            continue
        need = torch.tensor([[x in formula.atoms() for x in BASE_ATOMS]] * 8)
        layout = sample_layout(8, gen, required=need)
        found = [(m, s) for m, s in zip(layout_to_maps(*layout),
                                        solve_batch([ground(formula)] * 8, layout, gen),
                                        strict=True)
                 if s is not None and not s.at_start and accepts(ground(formula), s.trace)]
        if len(found) < demos:
            continue
        seen.add(sentence)
        out.append(Command(f"joined-{len(out)}", sentence,
                           tuple(Demo(m, tuple(s.actions), tuple(map(tuple, s.trace)))
                                 for m, s in found[:demos]), str(formula)))
    write_commands(d / "val.jsonl", out)
    return out
