"""Atomic checkpoint writes, checksums, and clear errors on bad files."""

import zipfile
from pathlib import Path

import pytest
import torch
from tensordict import TensorDict

from ltl_torchrl.envs import Map
from ltl_torchrl.ltl import parse
from ltl_torchrl.train.checkpoint import (
    CheckpointError,
    load_checkpoint,
    payload_digest,
    save_checkpoint,
)

RELEASED = Path(__file__).parents[2] / "checkpoints" / "parser-supervised.pt"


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


def _zero_inside_largest_record(src, dst, n=64):
    """Copy ``src`` to ``dst`` with ``n`` bytes zeroed in the middle of its largest tensor."""
    with zipfile.ZipFile(src) as z:
        info = max(z.infolist(), key=lambda i: i.file_size)
    raw = bytearray(src.read_bytes())
    start = info.header_offset + 30 + len(info.filename) + len(info.extra) + info.file_size // 2
    raw[start:start + n] = bytes(n)
    dst.write_bytes(raw)
    return dst


def test_corrupted_bytes_are_refused_by_every_loader(tmp_path):
    """A checksummed file with 64 zeroed bytes fails to load (load_checkpoint, load_parser and
    load_planner alike), where it used to load with changed weights."""
    from ltl_torchrl.models import CompositionalPlanner, load_parser, load_planner, save_planner

    payload = load_checkpoint(RELEASED, kind="parser")
    assert "sha256" not in payload  # released before checksums: still loads
    good = save_checkpoint(tmp_path / "parser.pt", payload)
    assert torch.load(good, weights_only=True)["sha256"] == payload_digest(payload)
    assert "sha256" not in load_checkpoint(good) and load_parser(good) is not None
    bad = _zero_inside_largest_record(good, tmp_path / "bad.pt")
    for load in (load_checkpoint, load_parser):
        with pytest.raises(CheckpointError, match="bad.pt is corrupted"):
            load(bad)
    save_planner(CompositionalPlanner(), tmp_path / "planner.pt")
    bad = _zero_inside_largest_record(tmp_path / "planner.pt", tmp_path / "bad-planner.pt")
    with pytest.raises(CheckpointError, match="is corrupted"):
        load_planner(bad)


def test_digest_covers_every_kind_of_entry():
    td = TensorDict({"x": torch.arange(4), "text": ["F apple", "G tree", "F pear", "F flag"]},
                    [4])
    payload = {"kind": "k", "td": td, "set": {frozenset({"a", "b"}), "c"}, "list": [1, 2.5, "x"],
               "map": Map(agent=(1, 1)), "f": parse("F apple"), "b": torch.tensor([True])}
    digest = payload_digest(payload)
    assert payload_digest({**payload, "sha256": "anything"}) == digest
    for key, other in [("list", [1, 2.5, "y"]), ("b", torch.tensor([False])),
                       ("td", td.apply(lambda t: t + 1)), ("map", Map(agent=(1, 2))),
                       ("set", {frozenset({"a"}), "c"}), ("f", parse("F pear"))]:
        assert payload_digest({**payload, key: other}) != digest, key
