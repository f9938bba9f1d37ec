"""Dataset files: round trip, validation errors that name file/line/field, weak-supervision
files without formulas, and the replay check."""

import json

import pytest

from ltl_torchrl.data import (
    Command,
    DatasetError,
    Demo,
    check_file,
    load_commands,
    replay,
    write_commands,
)
from ltl_torchrl.data.__main__ import main
from ltl_torchrl.envs.maps import Map

MAP = {"size": 7, "agent": [3, 3], "facing": "down", "objects": {"apple": [1, 3], "tree": [5, 5]}}
GOOD = {
    "id": "x-0",
    "sentence": "eventually take the apple",
    "formula": "F apple",
    "class": "guarantee",
    "demos": [
        {
            "map": MAP,
            "actions": ["up", "use"],
            "trace": [["closer_apple", "closer_tree"], ["closer_apple"], ["apple", "closer_apple"]],
        }
    ],
}


def write_lines(tmp_path, *objs, name="d.jsonl"):
    path = tmp_path / name
    lines = [o if isinstance(o, str) else json.dumps(o) for o in objs]
    path.write_text("\n".join(lines) + "\n")
    return str(path)


def with_changes(**changes):
    """GOOD with fields replaced; keys 'demo.<field>' or 'map.<field>' reach inside."""
    obj = json.loads(json.dumps(GOOD))
    for key, value in changes.items():
        parts = key.split(".")
        target = obj
        if parts[0] == "demo":
            target, parts = obj["demos"][0], parts[1:]
        elif parts[0] == "map":
            target, parts = obj["demos"][0]["map"], parts[1:]
        if value is _DROP:
            del target[parts[0]]
        else:
            target[parts[0]] = value
    return obj


_DROP = object()


def test_round_trip(tmp_path):
    path = write_lines(tmp_path, GOOD)
    [c] = load_commands(path, require_formula=True)
    assert c == Command(
        id="x-0",
        sentence="eventually take the apple",
        formula="F apple",
        cls="guarantee",
        demos=(
            Demo(
                map=Map(agent=(3, 3), facing="down", objects={"apple": (1, 3), "tree": (5, 5)}),
                actions=("up", "use"),
                trace=(
                    ("closer_apple", "closer_tree"), ("closer_apple",), ("apple", "closer_apple")
                ),
            ),
        ),
    )
    out = tmp_path / "out.jsonl"
    write_commands(out, [c])
    assert load_commands(out) == [c]
    assert json.loads(out.read_text()) == GOOD  # the writer emits the documented schema
    assert [list(s) for s in c.demos[0].trace] == replay(c.demos[0])


BAD = [  # (line object, field named in the error, words in the message)
    ('{"sentence": "x", "demos": [}', "json", "not valid JSON"),
    ("[1, 2]", "json", "expected an object"),
    (with_changes(sentence=_DROP), "sentence", "missing"),
    (with_changes(sentence=""), "sentence", "non-empty string"),
    (with_changes(colour="red"), "colour", "unknown field"),
    (with_changes(formula="G (apple"), "formula", "expected"),
    (with_changes(formula="F banana"), "formula", "banana"),
    (with_changes(formula="F closer_apple"), "formula", "closer_apple"),
    (with_changes(**{"class": "liveness"}), "class", "unknown class"),
    (with_changes(demos=[]), "demos", "non-empty list"),
    (
        with_changes(**{"demo.actions": ["up", "jump"]}),
        "demos[0].actions[1]",
        "unknown action 'jump'",
    ),
    (
        with_changes(**{"demo.actions": ["up"] * 21, "demo.trace": [[]] * 22}),
        "demos[0].actions",
        "horizon",
    ),
    (
        with_changes(**{"demo.trace": [[], ["closer_apple"]]}),
        "demos[0].trace",
        "expected len(actions) + 1 = 3",
    ),
    (
        with_changes(**{"demo.trace": [[], ["closer_banana"], []]}),
        "demos[0].trace[1]",
        "unknown proposition 'closer_banana'",
    ),
    (
        with_changes(**{"demo.trace": [[], "apple", []]}),
        "demos[0].trace[1]",
        "list of propositions",
    ),
    (with_changes(**{"demo.map": _DROP}), "demos[0].map", "missing"),
    (with_changes(**{"map.agent": [3, 7]}), "demos[0].map.agent", "out of the 7x7 map"),
    (
        with_changes(**{"map.agent": [1, 3]}),
        "demos[0].map.objects.apple",
        "already taken by the robot",
    ),
    (
        with_changes(**{"map.objects": {"apple": [1, 3], "pear": [1, 3]}}),
        "demos[0].map.objects.pear",
        "already taken by the apple",
    ),
    (
        with_changes(**{"map.objects": {"banana": [0, 0]}}),
        "demos[0].map.objects",
        "unknown object 'banana'",
    ),
    (
        with_changes(**{"map.objects": {"apple": [-1, 0]}}),
        "demos[0].map.objects.apple",
        "out of the 7x7",
    ),
    (with_changes(**{"map.objects": {"apple": [1]}}), "demos[0].map.objects.apple", "[row, col]"),
    (with_changes(**{"map.facing": "north"}), "demos[0].map.facing", "unknown facing"),
    (with_changes(**{"map.size": 9}), "demos[0].map.size", "only 7x7"),
]


@pytest.mark.parametrize("obj,field,words", BAD, ids=[b[1] + ":" + b[2] for b in BAD])
def test_malformed_lines_name_file_line_and_field(tmp_path, obj, field, words):
    path = write_lines(tmp_path, GOOD, "", obj)  # the bad command is on line 3
    with pytest.raises(DatasetError) as info:
        load_commands(path)
    e = info.value
    assert isinstance(e, ValueError)
    assert (e.path, e.line, e.field) == (path, 3, field)
    assert str(e).startswith(f"{path}:3: {field}: ") and words in str(e)
    assert "\n" not in str(e)  # one readable line


def test_formula_errors_carry_the_parser_message(tmp_path):
    path = write_lines(tmp_path, with_changes(formula="G (apple"))
    with pytest.raises(DatasetError, match=r'formula: .*"G \(apple"'):
        load_commands(path)


def test_file_without_formulas_loads_and_replays_missing_traces(tmp_path):
    line = {"sentence": "grab the apple", "demos": [{"map": MAP, "actions": ["up", "use"]}]}
    path = write_lines(tmp_path, line, line, name="weak.jsonl")
    a, b = load_commands(path)
    assert a.formula is None and a.cls is None and a.parsed is None
    assert (a.id, b.id) == ("weak.jsonl:1", "weak.jsonl:2")
    start = ("closer_apple", "closer_tree")
    assert a.demos[0].trace == (start, ("closer_apple",), ("apple", "closer_apple"))
    with pytest.raises(DatasetError, match="weak.jsonl:1: formula: missing"):
        load_commands(path, require_formula=True)
    with pytest.raises(DatasetError, match=r"demos\[0\].trace: missing"):
        load_commands(path, replay_missing=False)
    assert check_file(write_lines(tmp_path, line, name="one.jsonl"))["with_formula"] == 0
    with pytest.raises(DatasetError, match="weak.jsonl:2: line: repeats the command of line 1"):
        check_file(path)  # loading may repeat a command; the checker refuses it


def test_check_detects_tampered_traces_and_wrong_formulas(tmp_path):
    assert check_file(write_lines(tmp_path, GOOD))["demos"] == 1
    tampered = with_changes(
        **{"demo.trace": [["closer_apple", "closer_tree"], [], ["apple", "closer_apple"]]}
    )
    with pytest.raises(
        DatasetError, match=r":1: demos\[0\].trace\[1\]: stored \[\] but the replay"
    ):
        check_file(write_lines(tmp_path, tampered))
    wrong = with_changes(formula="F tree")
    with pytest.raises(DatasetError, match=r"does not satisfy the grounded formula of 'F tree'"):
        check_file(write_lines(tmp_path, wrong))


def test_cli_reports_errors_as_one_line_with_exit_code_2(tmp_path, capsys):
    path = write_lines(tmp_path, GOOD, with_changes(**{"demo.actions": ["up", "jump"]}))
    assert main(["check", path]) == 2
    err = capsys.readouterr().err
    assert err.count("\n") == 1 and "d.jsonl:2: demos[0].actions[1]: unknown action 'jump'" in err
    assert "Traceback" not in err
    assert main(["check", str(tmp_path / "missing.jsonl")]) == 2
    assert main(["stats", str(tmp_path / "nowhere")]) == 2
    capsys.readouterr()
    good = write_lines(tmp_path, GOOD, name="good.jsonl")
    assert main(["check", good]) == 0
    assert "good.jsonl: OK: 1 commands" in capsys.readouterr().out


def _raw(tmp_path, name, data: bytes):
    path = tmp_path / name
    path.write_bytes(data)
    return str(path)


def test_check_gaps_are_one_error_line_each(tmp_path, capsys):
    """Duplicate ids, repeated commands, duplicate JSON keys, a class that is not the formula's,
    an empty file, binary or non-UTF-8 bytes: each one ``error: FILE:LINE: what``, exit 2."""
    good = json.dumps(GOOD)
    other = json.dumps(with_changes(sentence="take the apple eventually"))
    no_id = json.dumps(with_changes(id=_DROP))
    cases = {
        "ids.jsonl": (f"{good}\n{other}\n".encode(), ":2: id: 'x-0' is also the id of line 1"),
        "lines.jsonl": (f"{no_id}\n{no_id}\n".encode(), ":2: line: repeats the command of line 1"),
        "keys.jsonl": (good.replace('"id": "x-0"', '"id": "x-0", "id": "x-1"').encode(),
                       ":1: json: the key 'id' occurs twice in one object"),
        "map-keys.jsonl": (good.replace('"apple": [1, 3]', '"apple": [1, 3], "apple": [0, 0]')
                           .encode(), ":1: json: the key 'apple' occurs twice"),
        "class.jsonl": (json.dumps(with_changes(**{"class": "safety"})).encode(),
                        ":1: class: 'safety' but 'F apple' is a guarantee formula"),
        "empty.jsonl": (b"\n\n", ":1: file: no command (the file is empty)"),
        "binary.jsonl": (good.encode() + b"\n\x00\x01PK\x03\x04", ":2: text: binary data"),
        "latin1.jsonl": (good.encode() + b"\n" + "caf\xe9".encode("latin-1"),
                         ":2: text: not UTF-8 text (byte 4 of the line is 0xe9)"),
    }
    for name, (data, words) in cases.items():
        path = _raw(tmp_path, name, data)
        assert main(["check", path]) == 2, name
        err = capsys.readouterr().err
        assert err.startswith(f"error: {path}{words}") and err.count("\n") == 1, (name, err)
    with pytest.raises(DatasetError, match="'x-0' is also the id of line 1"):
        load_commands(tmp_path / "ids.jsonl")  # the loader refuses duplicate ids too


def test_classes_outside_the_syntactic_shapes_are_not_judged(tmp_path):
    """The open grammar's sequences (``F (a & F b)``) have no syntactic class: not checked."""
    line = with_changes(formula="F (apple & F tree)", **{"class": "guarantee"})
    [c] = load_commands(write_lines(tmp_path, line))
    assert c.cls == "guarantee"
