"""How much worse a planner imitates fresh oracle demonstrations than those it was trained on.

The imitation loss (:class:`~ltl_torchrl.losses.imitation.PlannerImitation`) and the share of
states where the planner's top action is the demonstrated one, on ``--n`` demonstrations drawn
from a run's cached ``demos.pt`` (the training set) and on ``--n`` fresh ones from the same
sampler (:func:`~ltl_torchrl.train.planner.utils.make_demos`, another seed; held-out formulas
are never drawn). A gap says the student is short of data, not of capacity.

    OMP_NUM_THREADS=1 .venv/bin/python scripts/imitation_gap.py \
        [--checkpoint checkpoints/planner.pt] [--demos runs/planner/demos.pt] [--n 3000]
"""

from __future__ import annotations

import argparse

import torch
from tensordict import TensorDict

from ltl_torchrl.losses.imitation import PlannerImitation
from ltl_torchrl.models.planner_checkpoint import load_planner
from ltl_torchrl.train.checkpoint import load_checkpoint
from ltl_torchrl.train.planner.utils import EnvConfig, make_demos


@torch.no_grad()
def imitation_metrics(loss: PlannerImitation, rows: TensorDict, batch: int = 500) -> dict:
    """Imitation NLL and top-action accuracy per labelled state of ``rows`` (the loss's
    per-batch means, weighted by each batch's labelled states)."""
    keys = ("loss_imitation", "accuracy")
    total, states = dict.fromkeys(keys, 0.0), 0
    for i in range(0, len(rows), batch):
        part = rows[i: i + batch]
        n = int((part["distance"] > 0).sum())  # the states the loss averages over
        out = loss(part)
        total = {k: total[k] + float(out[k]) * n for k in keys}
        states += n
    return {k: v / max(states, 1) for k, v in total.items()}


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("--checkpoint", default="checkpoints/planner.pt")
    ap.add_argument("--demos", default="runs/planner/demos.pt",
                    help="the run's cached oracle demonstrations (its training set)")
    ap.add_argument("--n", type=int, default=3000)
    ap.add_argument("--seed", type=int, default=424242)
    args = ap.parse_args()
    torch.set_num_threads(1)
    net = load_planner(args.checkpoint).eval()
    loss = PlannerImitation(net)
    cached = load_checkpoint(args.demos, kind="planner_demos")
    train = cached["demos"]
    env = EnvConfig(**cached["key"]["env"])
    pick = torch.randperm(len(train), generator=torch.Generator().manual_seed(args.seed))
    for name, rows in (("training demonstrations", train[pick[: args.n]]),
                       ("fresh demonstrations", make_demos(env, args.n, seed=args.seed))):
        m = imitation_metrics(loss, rows)
        print(f"{name:>24}: nll {m['loss_imitation']:.3f}  accuracy {m['accuracy']:.3f}")


if __name__ == "__main__":
    main()
