"""Atomic checkpoint writes and clear errors on bad files."""

import pytest
import torch

from ltl_torchrl.trainer.checkpoint import CheckpointError, load_checkpoint, save_checkpoint


def test_round_trip_and_kind_check(tmp_path):
    path = save_checkpoint(tmp_path / "a" / "ck.pt", {"kind": "planner", "w": torch.arange(3)})
    payload = load_checkpoint(path, kind="planner")
    assert torch.equal(payload["w"], torch.arange(3))
    with pytest.raises(CheckpointError, match="'planner' checkpoint, expected 'parser'"):
        load_checkpoint(path, kind="parser")


def test_failed_write_keeps_old_file_and_leaves_no_temp(tmp_path):
    path = save_checkpoint(tmp_path / "ck.pt", {"kind": "x", "v": 1})

    class Unpicklable:
        def __reduce__(self):
            raise RuntimeError("boom")

    with pytest.raises(RuntimeError, match="boom"):
        save_checkpoint(path, {"kind": "x", "v": Unpicklable()})
    assert load_checkpoint(path)["v"] == 1
    assert sorted(p.name for p in tmp_path.iterdir()) == ["ck.pt"]


@pytest.mark.parametrize("content", [b"", b"not a torch file", b"PK\x03\x04garbage"])
def test_garbage_file_gives_one_clear_error(tmp_path, content):
    path = tmp_path / "bad.pt"
    path.write_bytes(content)
    with pytest.raises(CheckpointError, match="not a readable torch file"):
        load_checkpoint(path)


def test_missing_and_non_dict(tmp_path):
    with pytest.raises(CheckpointError, match="does not exist"):
        load_checkpoint(tmp_path / "nope.pt")
    torch.save([1, 2], tmp_path / "list.pt")
    with pytest.raises(CheckpointError, match="holds a list"):
        load_checkpoint(tmp_path / "list.pt")
