"""Experiment dashboards through TorchRL loggers: CSV always, wandb (offline by default), TB.

Scalars, and rendered executions of the robot as videos (:func:`log_executions`). The GIFs for
wandb are encoded with Pillow (:func:`~ltl_torchrl.envs.render.save_gif`), so no video
library is needed.
"""

from __future__ import annotations

import hashlib
import io
import os
from collections.abc import Sequence
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np
import torch
from torch import Tensor, nn
from torchrl.record.loggers import Logger, TensorboardLogger, WandbLogger
from torchrl.record.loggers.csv import CSVLogger

from ltl_torchrl.envs.maps import Map
from ltl_torchrl.envs.render import render_execution, save_gif
from ltl_torchrl.ltl import Formula
from ltl_torchrl.models import rollout
from ltl_torchrl.train.common import ConfigError

VIDEO_FPS = 2  # one frame per robot step: slow enough to follow


@dataclass
class LoggerConfig:
    """The ``logger`` config group."""

    wandb: bool = True
    wandb_mode: str = "offline"  # "offline" (sync later with `wandb sync`) or "online"
    project: str = "ltl_torchrl"
    tensorboard: bool = False
    video_interval: int = 1  # rendered executions every this many epochs (0: none)


def frame_grid(frames: Tensor, cols: int = 7) -> np.ndarray:
    """``uint8 [H', W', 3]``: the frames ``[T, 3, H, W]`` in rows of ``cols``, a still of a
    video for TensorBoard (its GIF encoder needs ``moviepy.editor``, gone in moviepy 2)."""
    t, c, h, w = frames.shape
    rows = -(-t // cols)
    pad = frames.new_full((rows * cols - t, c, h, w), 255)
    grid = torch.cat([frames, pad]).reshape(rows, cols, c, h, w).permute(0, 3, 1, 4, 2)
    return grid.reshape(rows * h, cols * w, c).numpy()


class Loggers:
    """Fan one ``log_scalar``/``log_metrics`` call out to every configured TorchRL logger."""

    def __init__(self, loggers: list[Logger]):
        self.loggers = loggers

    def log_scalar(self, name: str, value: float, step: int | None = None) -> None:
        for logger in self.loggers:
            logger.log_scalar(name, float(value), step=step)

    def log_metrics(self, metrics: dict[str, float], step: int | None = None) -> None:
        for name, value in metrics.items():
            self.log_scalar(name, value, step=step)

    def log_video(self, name: str, frames: Tensor, step: int) -> None:
        """Log ``frames`` (``uint8 [T, 3, H, W]``) as the video ``name`` at ``step``.

        CSV: ``<csv dir>/videos/<name>_<step>.pt`` (``torch.load`` gives ``[1, T, 3, H, W]``);
        wandb: a GIF (``VIDEO_FPS``) in the media panel; TensorBoard: an image of the frames
        in rows of 7 (:func:`frame_grid`).
        """
        if frames.dtype != torch.uint8 or frames.dim() != 4 or frames.shape[1] != 3:
            raise ValueError(f"frames must be a uint8 [T, 3, H, W] tensor, got {frames.dtype} "
                             f"{list(frames.shape)}")
        for logger in self.loggers:
            if isinstance(logger, WandbLogger):
                import wandb

                gif = io.BytesIO()
                save_gif(frames, gif, fps=VIDEO_FPS)
                gif.seek(0)
                logger.log_metrics({name: wandb.Video(gif, format="gif")}, step=step)
            elif isinstance(logger, TensorboardLogger):
                logger.experiment.add_image(name, frame_grid(frames), step, dataformats="HWC")
            else:
                logger.log_video(name, frames[None], step=step, fps=VIDEO_FPS)

    def log_hparams(self, cfg: dict[str, Any]) -> None:
        for logger in self.loggers:
            logger.log_hparams(cfg)

    def close(self) -> None:
        for logger in self.loggers:
            close = getattr(getattr(logger, "experiment", None), "finish", None)
            if callable(close):
                close()


def make_loggers(cfg: LoggerConfig, run_dir: str | Path, exp_name: str) -> Loggers:
    """CSV under ``run_dir/csv``, wandb under ``run_dir/wandb``, TensorBoard under ``run_dir/tb``.
    """
    if cfg.video_interval < 0:
        raise ConfigError(f"logger.video_interval must be >= 0 (0: no videos), "
                          f"got {cfg.video_interval}")
    run_dir = Path(run_dir).absolute()
    loggers: list[Logger] = [CSVLogger(exp_name, log_dir=str(run_dir / "csv"))]
    if cfg.wandb:
        os.environ.setdefault("WANDB_SILENT", "true")
        loggers.append(
            WandbLogger(
                exp_name,
                offline=cfg.wandb_mode == "offline",
                save_dir=str(run_dir),
                id=wandb_run_id(run_dir),  # a resumed run continues the same wandb run
                resume="allow",
                project=cfg.project,
                log_env_packages=False,
            )
        )
    if cfg.tensorboard:
        loggers.append(TensorboardLogger(exp_name, log_dir=str(run_dir / "tb")))
    return Loggers(loggers)


def wandb_run_id(run_dir: Path) -> str:
    """The wandb run id of a run directory, the same every time the run (re)starts."""
    return hashlib.sha1(str(Path(run_dir).absolute()).encode()).hexdigest()[:16]


def trim_csv_scalars(run_dir: str | Path, last_step: int) -> int:
    """Drop the CSV scalar rows logged after ``last_step`` (``step,value`` lines): a run killed
    after logging an epoch but before checkpointing it logs that epoch again when it resumes.
    Returns how many rows went."""
    dropped = 0
    for path in Path(run_dir).glob("csv/*/scalars/**/*.csv"):
        lines = path.read_text().splitlines(keepends=True)
        kept = [ln for ln in lines if not ln.strip() or float(ln.split(",", 1)[0]) <= last_step]
        if len(kept) != len(lines):
            dropped += len(lines) - len(kept)
            path.write_text("".join(kept))
    return dropped


def log_executions(logger: Loggers, planner: nn.Module, formulas: Sequence[Formula | str],
                   maps: Sequence[Map], step: int, tag: str = "exec") -> dict[str, Any]:
    """Execute each formula on its map with the planner (greedy, at most ``W.HORIZON``
    steps) and log the rendered execution as the video ``<tag>/<i>``, captioned with the
    formula and its verdict; returns :func:`~ltl_torchrl.models.rollout`'s output."""
    out = rollout(planner, formulas, maps, greedy=True)
    for i, (f, m, actions, ok) in enumerate(
            zip(formulas, maps, out["actions"], out["success"].tolist(), strict=True)):
        caption = f"{f} - {'success' if ok else 'failure'}"
        logger.log_video(f"{tag}/{i}", render_execution(m, actions, caption=caption), step)
    return out
