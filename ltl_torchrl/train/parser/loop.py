"""The epoch loop the parser trainers share (``train.parser.supervised``, ``.seq2seq``,
``.weak``): a run directory with a resumable checkpoint and a time budget, an optimizer step,
minibatch epochs over a replay buffer or a fixed dataset, and the validation metrics that
select the exported epoch."""

from __future__ import annotations

import math
import time
from collections.abc import Callable, Sequence

import torch
from omegaconf import OmegaConf
from tensordict import TensorDict
from torchrl.data import LazyTensorStorage, ReplayBuffer
from torchrl.data.replay_buffers.samplers import SamplerWithoutReplacement
from tqdm.auto import tqdm

from ltl_torchrl.data import Command
from ltl_torchrl.envs.parse_env import accepts_all
from ltl_torchrl.ltl import equivalent
from ltl_torchrl.models import Parser
from ltl_torchrl.train.checkpoint import load_checkpoint, save_checkpoint
from ltl_torchrl.train.common import ConfigError, repo_path, run_dir, save_config
from ltl_torchrl.train.loggers import Loggers, make_loggers, trim_csv_scalars
from ltl_torchrl.train.parser.config import Config, check_run
from ltl_torchrl.train.progress import epochs_left


class Run:
    """Run directory, loggers, resume state and the time budget of one training run."""

    def __init__(self, cfg: Config):
        check_run(cfg.run)
        self.cfg, self.dir = cfg, run_dir(repo_path(cfg.run.root), cfg.run.name)
        export = repo_path(cfg.run.export)  # this run's (the lock is held): a killed write's
        for leftover in export.parent.glob(f".{export.name}.*.tmp"):  # temporary file goes
            leftover.unlink(missing_ok=True)
        save_config(cfg, self.dir)
        self.last = self.dir / "checkpoint.pt"
        self.logger = make_loggers(cfg.logger, self.dir, cfg.run.name)
        self.start = time.monotonic()
        self.resumed: dict | None = None
        if cfg.run.resume and self.last.is_file():
            state = load_checkpoint(self.last, kind=f"{cfg.method}-train")
            saved = state["train_config"]  # runs from before model.embeddings fine-tuned
            saved["model"] = {"embeddings": "finetune", **saved["model"]}
            if saved != train_arch(cfg):
                raise ConfigError(f"{self.last} was made with another model/data config; "
                                  "use another run.name or run.resume=false")
            self.resumed = state
        self.before = float((self.resumed or {}).get("elapsed_s", 0.0))

    def elapsed(self) -> float:
        """Training seconds, summed over restarts (the ``run.max_minutes`` budget)."""
        return self.before + time.monotonic() - self.start

    def out_of_time(self) -> bool:
        return self.elapsed() > 60 * self.cfg.run.max_minutes

    def save(self, model, optim, epoch: int, best: tuple, history: list,
             state: dict | None = None) -> None:
        save_checkpoint(self.last, {
            "kind": f"{self.cfg.method}-train", "train_config": train_arch(self.cfg),
            "model": model.payload(), "optim": optim.state_dict(), "epoch": epoch,
            "best": best, "history": history, "rng": torch.get_rng_state(), "state": state,
            "elapsed_s": self.elapsed(),
        })


def train_arch(cfg: Config) -> dict:
    """What must match for a resume: model sizes, data, method, loss."""
    c = OmegaConf.to_container(OmegaConf.structured(cfg))
    return {k: c[k] for k in ("method", "data", "model", "seq2seq", "loss", "weak")}


def optimizer_step(optim: torch.optim.Optimizer, params, losses: TensorDict, clip: float
                   ) -> dict[str, float]:
    """One Adam step on the sum of the ``loss_*`` entries (gradient norm clipped); the
    detached scalars."""
    total = sum(v for k, v in losses.items() if k.startswith("loss_"))
    optim.zero_grad()
    total.backward()
    torch.nn.utils.clip_grad_norm_(params, clip)
    optim.step()
    return {k: float(v.detach()) for k, v in losses.items()}


def minibatch_epoch(rb: ReplayBuffer, steps: int, loss_fn: Callable, optim, params,
                    clip: float) -> dict[str, float]:
    """``steps`` minibatches from ``rb``, one step each; the mean of every scalar."""
    sums: dict[str, float] = {}
    for _ in range(steps):
        for k, v in optimizer_step(optim, params, loss_fn(rb.sample()), clip).items():
            sums[k] = sums.get(k, 0.0) + v / steps
    return sums


def dataset_epochs(cfg: Config, model, data: TensorDict, loss_fn: Callable):
    """``train_epoch`` for a fixed dataset: every row once per epoch, in minibatches.

    Each epoch gets a new buffer, so its order is drawn from the RNG state the checkpoint
    saves (a sampler kept across epochs holds the next order, drawn at the end of the last
    one, where a resumed run could not see it).
    """
    steps = math.ceil(len(data) / cfg.optim.batch_size)
    params = list(model.parameters())

    def epoch(_: int, optim) -> dict[str, float]:
        rb = ReplayBuffer(storage=LazyTensorStorage(len(data)),
                          sampler=SamplerWithoutReplacement(), batch_size=cfg.optim.batch_size)
        rb.extend(data)
        return minibatch_epoch(rb, steps, loss_fn, optim, params, cfg.optim.grad_clip)

    return epoch


def fit_epochs(cfg: Config, model, train_epoch: Callable[[int, torch.optim.Optimizer], dict],
               validate: Callable[[], dict], key: Callable[[dict], tuple], state=None,
               params: list | None = None, show: Callable[[Loggers, int], object] | None = None
               ) -> dict:
    """The shared epoch loop: ``train_epoch(epoch, optim)``, validation, selection of the best
    epoch (exported to ``run.export``), logs and a resumable checkpoint every epoch.

    ``state`` (``state_dict``/``load_state_dict``) is extra resumable training state (the IML
    memory, a learned baseline); ``params`` default to the model's; ``show(logger, step)``
    logs media (rendered executions) every ``logger.video_interval`` epochs.
    """
    run = Run(cfg)
    params = list(model.parameters()) if params is None else params
    optim = torch.optim.Adam(params, lr=cfg.optim.lr)
    epoch0, best, history = 0, None, []
    if run.resumed is not None:
        model.load_state_dict(run.resumed["model"]["state_dict"])
        optim.load_state_dict(run.resumed["optim"])
        torch.set_rng_state(run.resumed["rng"])
        if state is not None:
            state.load_state_dict(run.resumed["state"])
        epoch0, best, history = (run.resumed[k] for k in ("epoch", "best", "history"))
        trim_csv_scalars(run.dir, epoch0)  # rows of an epoch logged but never checkpointed
        print(f"resumed {run.last} at epoch {epoch0}")
    bar = tqdm(range(epoch0, cfg.optim.epochs), desc=cfg.run.name, unit="epoch",
               initial=epoch0, total=cfg.optim.epochs, disable=None)  # off without a TTY
    for epoch in bar:
        model.train()
        t0 = time.monotonic()
        for group in optim.param_groups:  # from the epoch alone, so a resumed run agrees
            group["lr"] = cfg.optim.lr * cfg.optim.lr_decay ** epoch
        sums = {**train_epoch(epoch, optim), "lr": optim.param_groups[0]["lr"]}
        model.eval()
        metrics = validate()
        score = key(metrics)
        improved = best is None or score > tuple(best)
        if improved:
            best = score
            save_checkpoint(repo_path(cfg.run.export),
                            model.payload(epoch=epoch + 1, val=metrics, method=cfg.method))
        row = {**{f"train/{k}": v for k, v in sums.items()},
               **{f"val/{k}": v for k, v in metrics.items()}, "time/epoch_s": time.monotonic() - t0,
               "time/train_min": run.elapsed() / 60}
        run.logger.log_metrics(row, step=epoch + 1)
        every = cfg.logger.video_interval
        if show is not None and every > 0 and (epoch + 1) % every == 0:
            show(run.logger, epoch + 1)
        history.append({"epoch": epoch + 1, **row})
        tqdm.write(f"epoch {epoch + 1:3d} " + " ".join(
            f"{k.split('/')[-1]}={v:.4g}" for k, v in row.items()) + (" *" if improved else ""))
        bar.set_postfix({f"val_{k}": round(v, 3) for k, v in metrics.items()})
        run.save(model, optim, epoch + 1, best, history,
                 state.state_dict() if state is not None else None)
        if run.out_of_time():
            tqdm.write(f"stopping: run.max_minutes={cfg.run.max_minutes} reached")
            break
        bar.total = epochs_left(epoch + 1, cfg.optim.epochs, run.elapsed(),
                                60 * cfg.run.max_minutes)  # the ETA under the time budget
        bar.refresh()
    bar.close()
    run.logger.close()
    return {"best": best, "history": history, "checkpoint": str(repo_path(cfg.run.export)),
            "run_dir": str(run.dir)}


def trim_padding(batch: TensorDict, **keys: str) -> TensorDict:
    """Cut padding: ``tokens`` to the longest ``length``, each of ``keys`` to its last non-PAD."""
    out = batch.clone(False)
    out.set("tokens", batch["tokens"][:, : int(batch["length"].max())])
    for k in keys:  # [B, L] or [B, M, L]: cut the last dimension
        ids = batch[k]
        width = int((ids != 0).long().sum(-1).max()) if ids.numel() else 1
        out.set(k, ids[..., : max(width, 1)])
    return out


def parser_val_metrics(parser: Parser, commands: Sequence[Command], mode: str = "greedy",
                       rewards=None) -> dict[str, float]:
    """Exec (all demo traces accepted) of ``mode`` parses, Exact (semantic equivalence) when
    every command carries its formula, and the mean reward when ``rewards`` (a
    ``FormulaRewards`` over ``commands``) is given."""
    preds = parser.parse([c.sentence for c in commands], mode=mode)
    n = max(len(commands), 1)
    out = {"exec": sum(accepts_all(p, [d.trace for d in c.demos])
                       for p, c in zip(preds, commands, strict=True)) / n}
    if all(c.formula is not None for c in commands):
        out["exact"] = sum(equivalent(p, c.parsed)
                           for p, c in zip(preds, commands, strict=True)) / n
    if rewards is not None:
        out["reward"] = float(rewards(list(range(len(commands))), preds).sum()) / n
    return out
