"""Logged scalars land in the CSV files and in an offline wandb run directory."""

from ltl_torchrl.trainer.loggers import LoggerConfig, make_loggers


def test_csv_and_offline_wandb_hold_the_scalars(tmp_path):
    loggers = make_loggers(LoggerConfig(wandb=True), tmp_path, "exp")
    for step in range(3):
        loggers.log_metrics({"train/reward": 0.5 * step, "eval/success": 1.0}, step=step)
    loggers.close()
    rows = (tmp_path / "csv" / "exp" / "scalars" / "train" / "reward.csv").read_text().split()
    assert [row.split(",") for row in rows] == [["0", "0.0"], ["1", "0.5"], ["2", "1.0"]]
    runs = list((tmp_path / "wandb").glob("offline-run-*/*.wandb"))
    assert len(runs) == 1 and runs[0].stat().st_size > 0
