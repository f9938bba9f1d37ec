"""Experiment dashboards through TorchRL loggers: CSV always, wandb (offline by default), TB."""

from __future__ import annotations

from dataclasses import dataclass
from pathlib import Path
from typing import Any

from torchrl.record.loggers import Logger
from torchrl.record.loggers.csv import CSVLogger


@dataclass
class LoggerConfig:
    """The ``logger`` config group."""

    wandb: bool = True
    wandb_mode: str = "offline"  # "offline" (sync later with `wandb sync`) or "online"
    project: str = "ltl_torchrl"
    tensorboard: bool = False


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
    run_dir = Path(run_dir).absolute()
    loggers: list[Logger] = [CSVLogger(exp_name, log_dir=str(run_dir / "csv"))]
    if cfg.wandb:
        import os

        from torchrl.record.loggers.wandb import WandbLogger

        os.environ.setdefault("WANDB_SILENT", "true")
        loggers.append(
            WandbLogger(
                exp_name,
                offline=cfg.wandb_mode == "offline",
                save_dir=str(run_dir),
                project=cfg.project,
                log_env_packages=False,
            )
        )
    if cfg.tensorboard:
        from torchrl.record.loggers.tensorboard import TensorboardLogger

        loggers.append(TensorboardLogger(exp_name, log_dir=str(run_dir / "tb")))
    return Loggers(loggers)
