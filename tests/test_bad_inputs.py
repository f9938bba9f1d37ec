"""docs/bad-inputs.md: each bad input of the table is run here, and what the user sees must be
what the table says. The table is generated from ``ROWS``: after a deliberate change, rewrite
it with ``UPDATE_BAD_INPUTS=1 python -m pytest -p no:xdist tests/test_bad_inputs.py``; the test
fails while the doc is stale."""

from __future__ import annotations

import contextlib
import io
import json
import os
import zipfile
from collections.abc import Callable
from pathlib import Path

import gymnasium
import torch

import ltl_torchrl.envs  # noqa: F401  (registers the Gymnasium ids)
from ltl_torchrl.cli.data import main as data_main
from ltl_torchrl.cli.eval import main as eval_main
from ltl_torchrl.envs import CraftEnv, CraftTaskEnv, Map
from ltl_torchrl.ltl import Atom, F, G, accepts, equivalence, equivalent, from_rpn, parse
from ltl_torchrl.models import CompositionalPlanner, save_planner
from ltl_torchrl.train.checkpoint import load_checkpoint, save_checkpoint

REPO = Path(__file__).resolve().parents[1]
DOC = REPO / "docs" / "bad-inputs.md"
PEAR_AHEAD = Map(agent=(0, 5), facing="left", objects={"pear": (0, 4)})  # `use` takes it
GOOD = {"id": "x-0", "sentence": "eventually take the apple", "formula": "F apple",
        "class": "guarantee", "demos": [{"map": {"agent": [3, 3], "facing": "down",
                                                 "objects": {"apple": [1, 3]}},
                                         "actions": ["up", "use"]}]}


def outcome(fn: Callable[[], object]) -> str:
    """What a caller of ``fn`` sees: its exception (type and first line) or its result (a
    ``str`` as it is: a command line's exit status and stderr, or a step's reward)."""
    try:
        result = fn()
    except Exception as err:  # noqa: BLE001  (the table shows whatever is raised)
        return f"{type(err).__name__}: {str(err).splitlines()[0]}"
    return result if isinstance(result, str) else f"returns {result!r}"


def cli(main, *argv: str) -> Callable[[], str]:
    """A command line run in-process: its exit status and its one stderr line."""

    def run() -> str:
        err = io.StringIO()
        with contextlib.redirect_stderr(err), contextlib.redirect_stdout(io.StringIO()):
            code = main(list(argv))
        lines = err.getvalue().strip().splitlines()
        assert len(lines) == 1 and "Traceback" not in err.getvalue(), err.getvalue()
        return f"exit {code}, stderr: {lines[0]}"

    return run


def craft_step(action, one_hot: bool = False, **env_kwargs) -> str:
    """Step ``F pear`` with the pear in front of the robot (``use`` would pay +1)."""
    env = CraftTaskEnv(formulas=[parse("F pear")], batch_size=[1], one_hot_actions=one_hot,
                       **env_kwargs)
    td = env.reset(maps=[PEAR_AHEAD])
    if action is not None:
        td["action"] = torch.tensor(action) if not isinstance(action, torch.Tensor) else action
    out = env.step(td)["next"]
    return f"reward {out['reward'].item()}"


def gym_step(action) -> tuple:
    env = gymnasium.make("ltl_torchrl/Craft-v0")
    env.reset(seed=0)
    return env.step(action)[1:4]


def conj(fs):
    out = fs[0]
    for f in fs[1:]:
        out = out & f
    return out


def limited_equivalence() -> bool:
    """An equivalent pair that is not a reordering, under a lowered bound."""
    old = equivalence.MAX_PRODUCT_TRANSITIONS
    equivalence.MAX_PRODUCT_TRANSITIONS = 1000
    try:
        gf = [G(F(Atom(f"p{i}"))) for i in range(8)]
        return equivalent(conj(gf), conj(gf[:-1] + [F(G(Atom("p7")))]))
    finally:
        equivalence.MAX_PRODUCT_TRANSITIONS = old


def write_files(root: Path) -> None:
    """The files the command-line rows read (relative names keep the table stable)."""
    good, other = json.dumps(GOOD), json.dumps({**GOOD, "sentence": "get the apple eventually"})
    no_id = json.dumps({k: v for k, v in GOOD.items() if k != "id"})
    files = {
        "dup-ids.jsonl": f"{good}\n{other}\n".encode(),
        "dup-lines.jsonl": f"{no_id}\n{no_id}\n".encode(),
        "dup-keys.jsonl": good.replace('"id": "x-0"', '"id": "x-0", "id": "x-1"').encode(),
        "class.jsonl": good.replace("guarantee", "safety").encode(),
        "empty.jsonl": b"",
        "binary.jsonl": b"PK\x03\x04\x00\x00",
        "latin1.jsonl": "caf\xe9\n".encode("latin-1"),
        "good.jsonl": f"{good}\n".encode(),
        "deep.txt": ("(" * 600 + "apple" + ")" * 600 + "\n").encode(),
    }
    for name, data in files.items():
        (root / name).write_bytes(data)
    torch.manual_seed(0)
    save_planner(CompositionalPlanner(obs_hidden=16, rnn_hidden=16, out_state=8),
                 root / "planner.pt")
    payload = load_checkpoint(REPO / "checkpoints" / "parser-supervised.pt", kind="parser")
    saved = save_checkpoint(root / "parser.pt", payload)
    with zipfile.ZipFile(saved) as z:
        info = max(z.infolist(), key=lambda i: i.file_size)
    raw = bytearray(saved.read_bytes())
    start = info.header_offset + 30 + len(info.filename) + len(info.extra) + info.file_size // 2
    raw[start:start + 64] = bytes(64)
    (root / "corrupted.pt").write_bytes(raw)


GF12 = [G(F(Atom(f"q{i}"))) for i in range(12)]
ROWS: list[tuple[str, str, Callable[[], object]]] = [
    # (section, input, what runs)
    ("Craft envs (TorchRL)", "`CraftTaskEnv` (`F pear`, pear ahead) stepped with action `[5]`",
     lambda: craft_step([5])),
    ("Craft envs (TorchRL)", "action `[4.9]` (float)", lambda: craft_step([4.9])),
    ("Craft envs (TorchRL)", "action `uint8 [255]`",
     lambda: craft_step(torch.tensor([255], dtype=torch.uint8))),
    ("Craft envs (TorchRL)", "action `[-1]`", lambda: craft_step([-1])),
    ("Craft envs (TorchRL)", "action `[True]` (bool)", lambda: craft_step([True])),
    ("Craft envs (TorchRL)", "one-hot env, soft one-hot `[[0.3, 0.7, 0, 0, 0]]`",
     lambda: craft_step([[0.3, 0.7, 0.0, 0.0, 0.0]], one_hot=True)),
    ("Craft envs (TorchRL)", "one-hot env, all-zero one-hot", lambda: craft_step(
        [[0, 0, 0, 0, 0]], one_hot=True)),
    ("Craft envs (TorchRL)", "one-hot env, index `[4]`", lambda: craft_step([4], one_hot=True)),
    ("Craft envs (TorchRL)", "`CraftEnv.step` of a tensordict without `action`",
     lambda: CraftEnv().step(CraftEnv().reset(maps=[PEAR_AHEAD]))),
    ("Craft envs (TorchRL)", "(for comparison) action `[4]`, `use`", lambda: craft_step([4])),
    ("Gymnasium", "`step(5)`", lambda: gym_step(5)),
    ("Gymnasium", "`step(\"1\")`", lambda: gym_step("1")),
    ("Gymnasium", "`step(True)`", lambda: gym_step(True)),
    ("Gymnasium", "`step(-1)`", lambda: gym_step(-1)),
    ("Gymnasium", "`step(None)`", lambda: gym_step(None)),
    ("Gymnasium", "`gymnasium.make(\"ltl_torchrl/CraftTask-v0\")` without `formula=`",
     lambda: gymnasium.make("ltl_torchrl/CraftTask-v0")),
    ("Maps", "`Map(agent=(2.9, 3.9))`", lambda: Map(agent=(2.9, 3.9))),
    ("Maps", "`Map(agent=(True, 1))`", lambda: Map(agent=(True, 1))),
    ("Maps", "`Map(agent=(\"2\", \"3\"))`", lambda: Map(agent=("2", "3"))),
    ("Maps", "`Map.from_json({\"agent\": [1, 1]})` (no facing)",
     lambda: Map.from_json({"agent": [1, 1]})),
    ("Formulas", "`parse` of 600 nested parentheses around `apple`",
     lambda: parse("(" * 600 + "apple" + ")" * 600)),
    ("Formulas", "`parse` of `apple & apple & …` (5,000 atoms)",
     lambda: parse(" & ".join(["apple"] * 5000))),
    ("Formulas", "`parse(\"G \" * 700 + \"apple\")`", lambda: parse("G " * 700 + "apple")),
    ("Formulas", "`from_rpn` of 5,000 `apple` and 4,999 `&`",
     lambda: from_rpn(["apple"] * 5000 + ["&"] * 4999)),
    ("Formulas", "`accepts(parse(\"F apple\"), [\"pineapple\"])`",
     lambda: accepts(parse("F apple"), ["pineapple"])),
    ("Formulas", "`accepts(parse(\"F apple\"), \"apple\")`",
     lambda: accepts(parse("F apple"), "apple")),
    ("Formulas", "`equivalent` of `G F q0 & … & G F q11` and its reversal (minutes before)",
     lambda: equivalent(conj(GF12), conj(GF12[::-1]))),
    ("Formulas", "`equivalent` of `G F p0 & … & G F p7` and the same with `F G p7`, under "
     "`MAX_PRODUCT_TRANSITIONS` lowered to 1,000 (the real bound: 200,000)", limited_equivalence),
    ("Checkpoints", "`python -m ltl_torchrl.eval parser --checkpoint corrupted.pt --split "
     "good.jsonl` (a checksummed parser with 64 bytes zeroed)",
     cli(eval_main, "parser", "--checkpoint", "corrupted.pt", "--split", "good.jsonl")),
    ("Checkpoints", "`load_checkpoint(\"checkpoints/parser-supervised.pt\")` (released before "
     "checksums)", lambda: sorted(load_checkpoint(REPO / "checkpoints" / "parser-supervised.pt"))),
    ("Dataset check", "`python -m ltl_torchrl.data check dup-ids.jsonl`",
     cli(data_main, "check", "dup-ids.jsonl")),
    ("Dataset check", "`... check dup-lines.jsonl` (one line twice, no ids)",
     cli(data_main, "check", "dup-lines.jsonl")),
    ("Dataset check", "`... check dup-keys.jsonl` (`\"id\"` twice in one object)",
     cli(data_main, "check", "dup-keys.jsonl")),
    ("Dataset check", "`... check class.jsonl` (`F apple` labelled `safety`)",
     cli(data_main, "check", "class.jsonl")),
    ("Dataset check", "`... check empty.jsonl`", cli(data_main, "check", "empty.jsonl")),
    ("Dataset check", "`... check binary.jsonl`", cli(data_main, "check", "binary.jsonl")),
    ("Dataset check", "`... check latin1.jsonl` (`café` in Latin-1)",
     cli(data_main, "check", "latin1.jsonl")),
    ("Evaluation", "`python -m ltl_torchrl.eval parser --beam 0 ...`",
     cli(eval_main, "parser", "--checkpoint", "parser.pt", "--split", "good.jsonl", "--beam",
         "0")),
    ("Evaluation", "`python -m ltl_torchrl.eval parser --max-len 0 ...`",
     cli(eval_main, "parser", "--checkpoint", "parser.pt", "--split", "good.jsonl",
         "--max-len", "0")),
    ("Evaluation", "`python -m ltl_torchrl.eval planner --formulas deep.txt` (600 parentheses)",
     cli(eval_main, "planner", "--checkpoint", "planner.pt", "--formulas", "deep.txt")),
]


def _cell(text: str) -> str:
    return text.replace("|", "\\|")


def render(seen: list[str]) -> str:
    """The markdown of the table (one section per kind of input)."""
    out = ["# Bad inputs and what the user sees", "",
           "Generated by `tests/test_bad_inputs.py`, which runs every row (CLIs in-process, from",
           "a directory holding the files named); rewrite it with",
           "`UPDATE_BAD_INPUTS=1 python -m pytest -p no:xdist tests/test_bad_inputs.py`.",
           "Every bad input is refused where it enters, with one message naming what and where:",
           "an exception for the APIs, one `error:` line and exit status 2 for the command lines.",
           ""]
    section = None
    for (kind, text, _), result in zip(ROWS, seen, strict=True):
        if kind != section:
            out += ["", f"## {kind}", "", "| input | what the user sees |", "|---|---|"]
            section = kind
        out.append(f"| {_cell(text)} | `{_cell(result)}` |")
    return "\n".join(out).replace("\n\n\n", "\n\n") + "\n"


def test_bad_inputs_doc_is_what_the_user_sees(tmp_path, monkeypatch):
    write_files(tmp_path)
    monkeypatch.chdir(tmp_path)
    seen = [outcome(fn) for _, _, fn in ROWS]
    assert not any("Traceback" in s or "RecursionError" in s for s in seen)
    text = render(seen)
    if os.environ.get("UPDATE_BAD_INPUTS"):
        DOC.write_text(text)
    assert DOC.is_file() and DOC.read_text() == text, (
        "docs/bad-inputs.md is stale: rerun with UPDATE_BAD_INPUTS=1 and review the diff")
