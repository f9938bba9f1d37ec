"""Run directories made before ``model.embeddings`` existed resume as fine-tuned runs."""

import pytest

from ltl_torchrl.train.checkpoint import save_checkpoint
from ltl_torchrl.train.common import ConfigError, validate
from ltl_torchrl.train.parser.config import Config
from ltl_torchrl.train.parser.loop import Run, train_arch


def old_run(tmp_path, embeddings: str) -> Run:
    cfg = validate({"model": {"embeddings": embeddings},
                    "run": {"root": str(tmp_path), "name": f"old-{embeddings}",
                            "export": str(tmp_path / "p.pt")},
                    "logger": {"wandb": False}}, Config, "parser")
    arch = train_arch(cfg)
    del arch["model"]["embeddings"]  # as saved before the setting
    save_checkpoint(tmp_path / f"old-{embeddings}" / "checkpoint.pt",
                    {"kind": "supervised-train", "train_config": arch})
    return Run(cfg)


def test_an_old_run_resumes_finetuned_and_refuses_frozen(tmp_path):
    assert old_run(tmp_path, "finetune").resumed is not None
    with pytest.raises(ConfigError, match="another model"):
        old_run(tmp_path, "frozen")
