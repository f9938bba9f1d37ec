"""Logged scalars and rendered executions land in the CSV files and in an offline wandb run
directory, where a user finds them."""

import sys

import numpy as np
import pytest
import torch
from PIL import Image

from ltl_torchrl.data import generate, write_commands
from ltl_torchrl.envs import Map
from ltl_torchrl.models import load_planner
from ltl_torchrl.train import loggers as loggers_module
from ltl_torchrl.train.common import REPO_ROOT, ConfigError
from ltl_torchrl.train.loggers import LoggerConfig, frame_grid, log_executions, make_loggers
from ltl_torchrl.trainer.__main__ import run_stage

PLANNER = REPO_ROOT / "checkpoints" / "planner.pt"


def test_csv_and_offline_wandb_hold_the_scalars(tmp_path):
    loggers = make_loggers(LoggerConfig(wandb=True), tmp_path, "exp")
    for step in range(3):
        loggers.log_metrics({"train/reward": 0.5 * step, "eval/success": 1.0}, step=step)
    loggers.close()
    rows = (tmp_path / "csv" / "exp" / "scalars" / "train" / "reward.csv").read_text().split()
    assert [row.split(",") for row in rows] == [["0", "0.0"], ["1", "0.5"], ["2", "1.0"]]
    runs = list((tmp_path / "wandb").glob("offline-run-*/*.wandb"))
    assert len(runs) == 1 and runs[0].stat().st_size > 0


# ---- rendered executions ---------------------------------------------------------------

FRAMES = torch.arange(4, dtype=torch.uint8).mul(60).reshape(4, 1, 1, 1).expand(4, 3, 12, 10)
MAP = Map(agent=(3, 3), facing="down", objects={"apple": (1, 3), "tree": (6, 6)})


def test_csv_video_is_a_file_holding_the_frames(tmp_path):
    loggers = make_loggers(LoggerConfig(wandb=False), tmp_path, "exp")
    loggers.log_video("val/exec/0", FRAMES, step=3)
    path = tmp_path / "csv" / "exp" / "videos" / "val" / "exec" / "0_3.pt"
    assert torch.equal(torch.load(path, weights_only=True), FRAMES[None])


def test_offline_wandb_run_holds_the_video_as_a_gif_without_a_video_library(tmp_path,
                                                                           monkeypatch):
    for module in ("moviepy", "imageio"):  # Pillow encodes it: neither may be needed
        monkeypatch.setitem(sys.modules, module, None)
    loggers = make_loggers(LoggerConfig(wandb=True), tmp_path, "exp")
    loggers.log_video("val/exec/0", FRAMES, step=1)
    loggers.close()
    gifs = list((tmp_path / "wandb").glob("offline-run-*/files/media/videos/val/exec/0_*.gif"))
    assert len(gifs) == 1
    with Image.open(gifs[0]) as gif:
        assert gif.n_frames == 4 and gif.size == (10, 12)
        for t in range(4):  # every frame exactly, at VIDEO_FPS
            gif.seek(t)
            assert gif.info["duration"] == 1000 // loggers_module.VIDEO_FPS
            assert (np.asarray(gif.convert("RGB")) == FRAMES[t].permute(1, 2, 0).numpy()).all()


def test_tensorboard_gets_the_frames_as_an_image(tmp_path):
    pytest.importorskip("tensorboard")
    from tensorboard.backend.event_processing.event_accumulator import EventAccumulator

    loggers = make_loggers(LoggerConfig(wandb=False, tensorboard=True), tmp_path, "exp")
    loggers.log_video("val/exec/0", FRAMES, step=5)
    loggers.loggers[-1].experiment.flush()
    events = EventAccumulator(str(tmp_path / "tb" / "exp")).Reload()
    (image,) = events.Images("val/exec/0")  # moviepy >= 2 has no moviepy.editor for TB's GIFs
    assert image.step == 5 and (image.width, image.height) == (7 * 10, 12)


def test_frame_grid_lays_frames_in_rows():
    grid = frame_grid(FRAMES, cols=3)  # 2 rows; the last two cells are white padding
    assert grid.shape == (24, 30, 3)
    assert (grid[12:, :10] == 180).all() and (grid[12:, 10:] == 255).all()


def test_bad_frames_and_interval_fail_clearly(tmp_path):
    loggers = make_loggers(LoggerConfig(wandb=False), tmp_path, "exp")
    with pytest.raises(ValueError, match=r"uint8 \[T, 3, H, W\]"):
        loggers.log_video("v", FRAMES.float(), step=0)
    with pytest.raises(ValueError, match=r"uint8 \[T, 3, H, W\]"):
        loggers.log_video("v", FRAMES[None], step=0)
    with pytest.raises(ConfigError, match="logger.video_interval must be >= 0"):
        make_loggers(LoggerConfig(wandb=False, video_interval=-1), tmp_path, "exp")


def test_log_executions_renders_the_planner_rollouts(tmp_path):
    loggers = make_loggers(LoggerConfig(wandb=False), tmp_path, "exp")
    planner = load_planner(PLANNER)
    out = log_executions(loggers, planner, ["F apple", "F tree"], [MAP, MAP], step=7, tag="ex")
    for i, actions in enumerate(out["actions"]):
        video = torch.load(tmp_path / "csv" / "exp" / "videos" / "ex" / f"{i}_7.pt")
        assert video.shape[:3] == (1, len(actions) + 1, 3)
        assert 0 < len(actions) <= 20
        grid = slice(-180, None)  # below the caption band
        assert not torch.equal(video[0, 0, :, grid], video[0, -1, :, grid])  # the robot moved


def test_weak_training_logs_executions_every_video_interval(tmp_path):
    data = tmp_path / "data"
    data.mkdir()
    commands = generate(num_commands=20, demos=1, seed=1).splits["train"][:4]
    for split in ("train", "val"):
        write_commands(data / f"{split}.jsonl", commands)
    run_stage("parser", {
        "method": "iml", "data": {"dir": str(data)},
        "model": dict(emb_dim=8, enc_hidden=8, dec_hidden=16, dec_emb=8, attn_dim=8,
                      glove=False, dropout=0.0, max_len=8),
        "optim": {"epochs": 4, "batch_size": 4},
        "weak": {"planner": str(PLANNER), "samples": 2, "commands": 4, "fit_passes": 1},
        "run": {"root": str(tmp_path), "name": "w", "export": str(tmp_path / "w.pt")},
        "logger": {"wandb": False, "video_interval": 2},
    })
    videos = tmp_path / "w" / "csv" / "w" / "videos" / "val" / "exec"
    assert sorted(p.name for p in videos.iterdir()) == ["0_2.pt", "0_4.pt", "1_2.pt", "1_4.pt"]


def test_a_resume_drops_the_rows_of_an_epoch_it_redoes(tmp_path):
    from ltl_torchrl.train.loggers import trim_csv_scalars

    scalars = tmp_path / "csv" / "run" / "scalars"
    (scalars / "val").mkdir(parents=True)
    (scalars / "val" / "exec.csv").write_text("1,0.5\n2,0.7\n3,0.72\n")
    (scalars / "lr.csv").write_text("1,0.002\n2,0.002\n")
    assert trim_csv_scalars(tmp_path, 2) == 1
    assert (scalars / "val" / "exec.csv").read_text() == "1,0.5\n2,0.7\n"
    assert (scalars / "lr.csv").read_text() == "1,0.002\n2,0.002\n"


def test_a_restarted_run_logs_into_the_same_wandb_run(tmp_path):
    from ltl_torchrl.train.loggers import wandb_run_id

    for step in range(2):  # the run, then its resume
        loggers = make_loggers(LoggerConfig(wandb=True), tmp_path, "exp")
        loggers.log_metrics({"train/reward": 1.0}, step=step)
        loggers.close()
    runs = [p.name for p in (tmp_path / "wandb").glob("offline-run-*")]
    run_id = wandb_run_id(tmp_path)
    assert len(runs) == 2 and all(run_id in name for name in runs), runs  # synced as one run
    assert wandb_run_id(tmp_path / "other") != run_id
