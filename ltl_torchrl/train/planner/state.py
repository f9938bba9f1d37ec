"""What a planner run keeps between restarts (progress, RNG states, atomic checkpoints) and
how it is measured on the held-out sets (``train.planner.pretrain``)."""

from __future__ import annotations

import dataclasses
import json
import random
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import numpy as np
import torch
from omegaconf import OmegaConf
from tensordict import TensorDictBase

from ltl_torchrl.envs.maps import Map
from ltl_torchrl.models.planner import CompositionalPlanner
from ltl_torchrl.train.checkpoint import CheckpointError, load_checkpoint, save_checkpoint
from ltl_torchrl.train.loggers import log_executions
from ltl_torchrl.train.planner.config import Config
from ltl_torchrl.train.planner.utils import (
    EvalItem,
    make_heldout_sets,
    run_episodes,
    success_table,
    uniform_policy,
    write_items,
)

CHECKPOINT_KIND = "planner"


@dataclass
class Progress:
    """What a checkpoint restores besides weights and optimizer."""

    iteration: int = 0
    frames: int = 0
    elapsed: float = 0.0  # seconds of training, summed over restarts
    imitation_epoch: int = 0  # imitation epochs done (behaviour cloning, then DAgger)
    imitation_elapsed: float = 0.0  # their seconds, summed over restarts
    last_eval: dict[str, float] = field(default_factory=dict)


def rng_state() -> dict[str, Any]:
    np_state = np.random.get_state()
    return {
        "python": random.getstate(),
        "numpy": [np_state[0], np_state[1].tolist(), *np_state[2:]],
        "torch": torch.get_rng_state(),
    }


def set_rng_state(state: dict[str, Any]) -> None:
    random.setstate(_tuples(state["python"]))
    name, keys, *rest = state["numpy"]
    np.random.set_state((name, np.asarray(keys, dtype=np.uint32), *rest))
    torch.set_rng_state(state["torch"])


def _tuples(x):
    return tuple(_tuples(v) for v in x) if isinstance(x, list | tuple) else x


def save_state(path: Path, net: CompositionalPlanner, optim, progress: Progress,
               cfg: Config) -> None:
    save_checkpoint(path, {
        "kind": CHECKPOINT_KIND,
        "planner_config": net.config.to_dict(),
        "state_dict": net.state_dict(),
        "optimizer": optim.state_dict(),
        "progress": dataclasses.asdict(progress),
        "rng": rng_state(),
        "config": OmegaConf.to_container(OmegaConf.structured(cfg)),
    })


def load_state(path: Path, net: CompositionalPlanner, optim) -> Progress:
    """Restore a training checkpoint into ``net`` and ``optim``.

    Raises:
        CheckpointError: not a planner checkpoint, or one of another architecture.
    """
    ckpt = load_checkpoint(path, kind=CHECKPOINT_KIND)
    try:
        net.load_state_dict(ckpt["state_dict"])
    except (ValueError, RuntimeError) as err:
        raise CheckpointError(
            f"cannot resume from {path}: {err}. Delete it, pass run.resume=false, or choose "
            "another run.name"
        ) from None
    optim.load_state_dict(ckpt["optimizer"])
    set_rng_state(ckpt["rng"])
    return Progress(**ckpt["progress"])


# ------------------------------------------------------------------------------ statistics
def episode_stats(data: TensorDictBase) -> dict[str, float]:
    """Statistics of the episodes that ended in ``data`` (and the mean reward per frame)."""
    nxt = data["next"]
    done = nxt["done"].squeeze(-1)
    out = {"train/reward": nxt["reward"].mean().item(), "train/episodes": float(done.sum())}
    if "task_reward" in nxt.keys():
        out["train/task_reward"] = nxt["task_reward"].mean().item()
    if done.any():
        task = nxt.get("task_reward", None)  # the unshaped reward when shaping is on
        final = (nxt["reward"] if task is None else task).squeeze(-1)[done]
        out["train/success_rate"] = (final > 0).float().mean().item()
        out["train/episode_length"] = nxt["world", "steps"][done].float().mean().item()
    return out


def evaluate(net: CompositionalPlanner, items: list[EvalItem], seed: int,
             random_baseline: bool = False) -> dict[str, float]:
    """Greedy success of ``net`` per held-out set (``eval/<set>``), and of the uniform random
    policy (``random/<set>``) if asked."""
    if not items:
        return {}
    success, lengths = run_episodes(net, items, greedy=True)
    metrics = {f"eval/{k}": v for k, v in success_table(items, success).items()}
    metrics["eval/episode_length"] = float(np.mean(lengths))
    if random_baseline:
        ok, _ = run_episodes(uniform_policy(net.config), items, greedy=False, seed=seed)
        metrics |= {f"random/{k}": v for k, v in success_table(items, ok).items()}
    return metrics


def heldout_items(cfg: Config, directory: Path) -> list[EvalItem]:
    """The held-out sets, cached in ``directory/heldout.jsonl`` (rebuilt when the eval or env
    settings that define them change)."""
    key = {"eval": dataclasses.asdict(cfg.eval) | {"interval": None},
           "heldout_fraction": cfg.env.heldout_fraction, "max_nodes": cfg.env.max_nodes,
           "class_max_size": cfg.env.class_max_size,
           "general_max_size": cfg.env.general_max_size, "horizon": cfg.env.horizon}
    path, meta = directory / "heldout.jsonl", directory / "heldout.meta.json"
    if path.is_file() and meta.is_file() and json.loads(meta.read_text()) == key:
        items = []
        for line in path.read_text().splitlines():
            d = json.loads(line)
            demo = d["demos"][0]
            items.append(EvalItem(d["formula"], d["class"], Map.from_json(demo["map"]),
                                  tuple(demo.get("actions", ()))))
        return items
    if cfg.eval.per_class <= 0 and cfg.eval.general <= 0:
        return []
    items = make_heldout_sets(cfg.env, cfg.eval.per_class, cfg.eval.general, cfg.eval.seed,
                              constructions=cfg.eval.constructions)
    write_items(path, items)
    meta.write_text(json.dumps(key))
    return items


def show_executions(cfg: Config, net: CompositionalPlanner, items: list[EvalItem], logger,
                    count: int, step: int, tag: str) -> None:
    """Rendered greedy executions of the first two held-out items, every
    ``logger.video_interval``-th evaluation (``count`` evaluations so far)."""
    every = cfg.logger.video_interval
    if items and every > 0 and count % every == 0:
        shown = items[:2]
        log_executions(logger, net, [it.formula for it in shown], [it.map for it in shown],
                       step, tag=tag)
