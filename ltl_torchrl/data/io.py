"""The dataset files: typed records, a validating loader and a byte-stable writer.

One command a line (JSON Lines)::

    {"class": "guarantee", "demos": [{"actions": ["up", "use"],
      "map": {"agent": [3, 3], "facing": "down", "objects": {"apple": [1, 3]}, "size": 7},
      "trace": [[], ["closer_apple"], ["apple", "closer_apple"]]}],
     "formula": "F apple", "id": "machine-0000", "sentence": "eventually take the apple"}

- ``sentence`` (str) and ``demos`` (non-empty list) are required; ``formula`` (canonical infix,
  *ungrounded*) is optional unless ``require_formula=True`` (weak supervision needs only the
  sentence and its demonstrations); ``class`` is optional, and must be the formula's
  (``ltl.syntactic_class``) when the formula has one; ``id`` defaults to ``"<file>:<line>"`` and
  is unique within a file. A key may not occur twice in one JSON object; lines are UTF-8 text.
- A demo has a ``map`` (``Map`` JSON, docs/design.md), ``actions`` (names from ``ACTIONS``) and
  optionally a ``trace``: the true propositions (``PROPOSITIONS`` names) at steps
  ``0..len(actions)``. Without a trace the loader computes it by replaying the actions.

Every problem raises one :class:`DatasetError` naming the file, the line and the field.

Examples:
    >>> import tempfile, os
    >>> path = os.path.join(tempfile.mkdtemp(), "mine.jsonl")
    >>> with open(path, "w") as f:
    ...     _ = f.write('{"sentence": "get the apple", "demos": [{"map": {"agent": [3, 3], '
    ...                 '"facing": "up", "objects": {"apple": [2, 3]}}, "actions": ["use"]}]}')
    >>> [c] = load_commands(path)  # no formula, no trace: the trace is replayed
    >>> c.formula, c.demos[0].trace
    (None, ((), ('apple', 'closer_apple')))
    >>> load_commands(path, require_formula=True)
    Traceback (most recent call last):
    ...
    ltl_torchrl.data.io.DatasetError: ...mine.jsonl:1: formula: missing (required)
"""

from __future__ import annotations

import json
import os
from collections.abc import Iterable, Iterator, Mapping, Sequence
from dataclasses import dataclass

from ltl_torchrl.envs import world as W
from ltl_torchrl.envs.maps import Map
from ltl_torchrl.ltl import (
    ACTIONS,
    BASE_ATOMS,
    CLASSES,
    FACINGS,
    PROPOSITIONS,
    Formula,
    LTLSyntaxError,
    parse,
    syntactic_class,
)

from .replay import replay_actions

SPLITS = ("train", "val", "test")
_PROP_ORDER = {p: i for i, p in enumerate(PROPOSITIONS)}


class DatasetError(ValueError):
    """A malformed dataset line; ``path``, ``line`` (1-based) and ``field`` say where."""

    def __init__(self, path: str, line: int, field: str, problem: str):
        self.path, self.line, self.field, self.problem = path, line, field, problem
        super().__init__(f"{path}:{line}: {field}: {problem}")


@dataclass(frozen=True)
class Demo:
    """One environment and its demonstration: a start map, the actions, and the trace."""

    map: Map
    actions: tuple[str, ...]
    trace: tuple[tuple[str, ...], ...]  # true propositions at steps 0..len(actions)

    def to_json(self) -> dict:
        return {
            "map": self.map.to_json(),
            "actions": list(self.actions),
            "trace": [list(step) for step in self.trace],
        }


@dataclass(frozen=True)
class Command:
    """A sentence, optionally its formula and class, and its demonstrations."""

    id: str
    sentence: str
    demos: tuple[Demo, ...]
    formula: str | None = None  # canonical infix over base atoms, ungrounded
    cls: str | None = None  # one of ltl.CLASSES

    @property
    def parsed(self) -> Formula | None:
        """The formula as a ``Formula`` (``None`` when the command has none)."""
        return None if self.formula is None else parse(self.formula)

    def to_json(self) -> dict:
        out: dict = {"id": self.id, "sentence": self.sentence}
        if self.formula is not None:
            out["formula"] = self.formula
        if self.cls is not None:
            out["class"] = self.cls
        out["demos"] = [d.to_json() for d in self.demos]
        return out


# ---- writing ---------------------------------------------------------------------------------


def dumps(obj) -> str:
    """The canonical JSON text of the dataset files: sorted keys, no NaN, ASCII, one line."""
    return json.dumps(obj, sort_keys=True, ensure_ascii=True, allow_nan=False)


def write_commands(path: str | os.PathLike, commands: Iterable[Command]) -> int:
    """Write commands as JSON Lines (byte-identical for equal inputs); returns the count."""
    n = 0
    with open(path, "w", encoding="utf-8", newline="\n") as f:
        for c in commands:
            f.write(dumps(c.to_json()) + "\n")
            n += 1
    return n


def write_json(path: str | os.PathLike, obj) -> None:
    """Write one JSON document (``stats.json``) with sorted keys and a fixed indentation."""
    with open(path, "w", encoding="utf-8", newline="\n") as f:
        f.write(json.dumps(obj, sort_keys=True, indent=2, ensure_ascii=True, allow_nan=False))
        f.write("\n")


# ---- reading ---------------------------------------------------------------------------------


def load_commands(
    path: str | os.PathLike, require_formula: bool = False, replay_missing: bool = True
) -> list[Command]:
    """Read and validate a JSON Lines file of commands; raise :class:`DatasetError` at the first
    problem (bad JSON, missing or mistyped field, unparsable formula, unknown action or
    proposition, invalid map, trace of the wrong length, ...).

    ``require_formula``: every line must carry a ``formula``. ``replay_missing``: a demo without
    ``trace`` gets the replayed one (otherwise a missing trace is an error).
    """
    return [c for _, c in read_commands(path, require_formula, replay_missing)]


def read_commands(
    path: str | os.PathLike, require_formula: bool = False, replay_missing: bool = True
) -> list[tuple[int, Command]]:
    """``(line number, command)`` for each command of ``path`` (:func:`parse_command` per line,
    arguments as in :func:`load_commands`); a second command with one ``id`` is an error."""
    path = os.fspath(path)
    out, lines = [], {}
    for number, text in read_lines(path):
        c = parse_command(text, path, number, require_formula, replay_missing)
        if c.id in lines:
            raise DatasetError(path, number, "id", f"{c.id!r} is also the id of line {lines[c.id]}")
        lines[c.id] = number
        out.append((number, c))
    return out


def read_lines(path: str) -> Iterator[tuple[int, str]]:
    """``(line number, text)`` for each non-blank line of ``path``; a missing file, a binary
    line (NUL bytes) or one that is not UTF-8 is a :class:`DatasetError` naming the line."""
    try:
        f = open(path, "rb")
    except OSError as e:
        raise DatasetError(path, 0, "file", e.strerror or str(e)) from None
    with f:
        for number, raw in enumerate(f, 1):
            nul = raw.find(b"\0")
            if nul >= 0:
                raise DatasetError(path, number, "text", f"binary data, not JSON Lines (byte "
                                   f"{nul + 1} of the line is NUL)")
            try:
                text = raw.decode("utf-8")
            except UnicodeDecodeError as e:
                raise DatasetError(path, number, "text", f"not UTF-8 text (byte {e.start + 1} of "
                                   f"the line is 0x{raw[e.start]:02x})") from None
            if text.strip():
                yield number, text


def load_dataset(
    directory: str | os.PathLike, require_formula: bool = True
) -> dict[str, list[Command]]:
    """The ``{train,val,test}.jsonl`` files of a generated dataset directory."""
    out = {}
    for split in SPLITS:
        out[split] = load_commands(os.path.join(directory, f"{split}.jsonl"), require_formula)
    return out


def parse_command(
    text: str,
    path: str = "<string>",
    line: int = 1,
    require_formula: bool = False,
    replay_missing: bool = True,
) -> Command:
    """Validate one JSON line into a :class:`Command` (errors as in :func:`load_commands`)."""

    def fail(field: str, problem: str):
        raise DatasetError(path, line, field, problem)

    try:
        obj = json.loads(text, object_pairs_hook=_unique_keys)
    except json.JSONDecodeError as e:
        fail("json", f"not valid JSON ({e.msg} at column {e.colno})")
    except _DuplicateKey as e:
        fail("json", f"the key {e.args[0]!r} occurs twice in one object")
    if not isinstance(obj, dict):
        fail("json", f"expected an object, got {_kind(obj)}")
    known = {"id", "sentence", "formula", "class", "demos"}
    extra = sorted(set(obj) - known)
    if extra:
        fail(extra[0], f"unknown field (known: {', '.join(sorted(known))})")

    cid = obj.get("id", f"{os.path.basename(path)}:{line}")
    if not isinstance(cid, str) or not cid:
        fail("id", f"expected a non-empty string, got {_kind(cid)}")
    sentence = _require(obj, "sentence", fail)
    if not isinstance(sentence, str) or not sentence.strip():
        fail("sentence", f"expected a non-empty string, got {_kind(sentence)}")

    formula = obj.get("formula")
    if formula is None:
        if require_formula:
            fail("formula", "missing (required)")
    else:
        if not isinstance(formula, str):
            fail("formula", f"expected a string, got {_kind(formula)}")
        try:
            parsed = parse(formula, atoms=BASE_ATOMS)
        except LTLSyntaxError as e:
            fail("formula", str(e).splitlines()[0])
        formula = str(parsed)  # canonical form

    cls = obj.get("class")
    if cls is not None and cls not in CLASSES:
        fail("class", f"unknown class {cls!r} (known: {', '.join(CLASSES)})")
    if cls is not None and formula is not None:
        shape = syntactic_class(parsed)  # None: a shape outside the classes' grammar
        if shape is not None and shape != cls:
            fail("class", f"{cls!r} but {formula!r} is a {shape} formula")

    demos = _require(obj, "demos", fail)
    if not isinstance(demos, list) or not demos:
        fail("demos", f"expected a non-empty list, got {_kind(demos)}")
    parsed_demos = tuple(
        _parse_demo(d, f"demos[{i}]", fail, replay_missing) for i, d in enumerate(demos)
    )
    return Command(id=cid, sentence=sentence, demos=parsed_demos, formula=formula, cls=cls)


def _parse_demo(obj, where: str, fail, replay_missing: bool) -> Demo:
    if not isinstance(obj, dict):
        fail(where, f"expected an object, got {_kind(obj)}")
    extra = sorted(set(obj) - {"map", "actions", "trace"})
    if extra:
        fail(f"{where}.{extra[0]}", "unknown field (known: actions, map, trace)")
    m = _parse_map(_require(obj, "map", fail, where), f"{where}.map", fail)

    actions = _require(obj, "actions", fail, where)
    if not isinstance(actions, list):
        fail(f"{where}.actions", f"expected a list, got {_kind(actions)}")
    for i, a in enumerate(actions):
        if a not in ACTIONS:
            fail(f"{where}.actions[{i}]", f"unknown action {a!r} (known: {', '.join(ACTIONS)})")
    if len(actions) > W.HORIZON:
        fail(f"{where}.actions", f"{len(actions)} actions exceed the {W.HORIZON}-step horizon")

    trace = obj.get("trace")
    if trace is None:
        if not replay_missing:
            fail(f"{where}.trace", "missing")
        trace = replay_actions(m, actions)
    if not isinstance(trace, list):
        fail(f"{where}.trace", f"expected a list of lists, got {_kind(trace)}")
    if len(trace) != len(actions) + 1:
        fail(
            f"{where}.trace",
            f"has {len(trace)} steps; expected len(actions) + 1 = {len(actions) + 1}",
        )
    steps = []
    for t, props in enumerate(trace):
        if not isinstance(props, list):
            fail(f"{where}.trace[{t}]", f"expected a list of propositions, got {_kind(props)}")
        for p in props:
            if p not in _PROP_ORDER:
                fail(f"{where}.trace[{t}]", f"unknown proposition {p!r}")
        if len(set(props)) != len(props):
            fail(f"{where}.trace[{t}]", "a proposition is listed twice")
        steps.append(tuple(sorted(props, key=_PROP_ORDER.__getitem__)))
    return Demo(map=m, actions=tuple(actions), trace=tuple(steps))


def _parse_map(obj, where: str, fail) -> Map:
    if not isinstance(obj, dict):
        fail(where, f"expected an object, got {_kind(obj)}")
    extra = sorted(set(obj) - {"size", "agent", "facing", "objects"})
    if extra:
        fail(f"{where}.{extra[0]}", "unknown field (known: agent, facing, objects, size)")
    size = obj.get("size", W.SIZE)
    if size != W.SIZE or isinstance(size, bool):
        fail(f"{where}.size", f"only {W.SIZE}x{W.SIZE} maps are supported, got {size!r}")

    def cell(value, field):
        ok = (
            isinstance(value, list)
            and len(value) == 2
            and all(isinstance(v, int) and not isinstance(v, bool) for v in value)
        )
        if not ok:
            fail(field, f"expected [row, col] integers, got {json.dumps(value)}")
        if not all(0 <= v < W.SIZE for v in value):
            fail(field, f"cell {value} is out of the {W.SIZE}x{W.SIZE} map")
        return tuple(value)

    agent = cell(_require(obj, "agent", fail, where), f"{where}.agent")
    facing = _require(obj, "facing", fail, where)
    if facing not in FACINGS:
        fail(f"{where}.facing", f"unknown facing {facing!r} (known: {', '.join(FACINGS)})")
    objects = obj.get("objects", {})
    if not isinstance(objects, dict):
        fail(f"{where}.objects", f"expected an object, got {_kind(objects)}")
    cells = {agent: "the robot"}
    for name, pos in objects.items():
        if name not in BASE_ATOMS:
            fail(f"{where}.objects", f"unknown object {name!r} (known: {', '.join(BASE_ATOMS)})")
        c = cell(pos, f"{where}.objects.{name}")
        if c in cells:
            fail(f"{where}.objects.{name}", f"cell {list(c)} is already taken by {cells[c]}")
        cells[c] = f"the {name}"
    try:
        return Map(agent=agent, facing=facing, objects=objects)
    except ValueError as e:  # anything Map rejects that the checks above did not name
        fail(where, str(e))


class _DuplicateKey(ValueError):
    """A key given twice in one JSON object (``json`` would keep the last one silently)."""


def _unique_keys(pairs: list[tuple[str, object]]) -> dict:
    obj = {}
    for key, value in pairs:
        if key in obj:
            raise _DuplicateKey(key)
        obj[key] = value
    return obj


def _require(obj: Mapping, key: str, fail, where: str | None = None):
    if key not in obj:
        fail(key if where is None else f"{where}.{key}", "missing (required)")
    return obj[key]


def _kind(value) -> str:
    if value is None:
        return "null"
    if value == "" or value == [] or value == {}:
        return {str: "an empty string", list: "an empty list", dict: "an empty object"}[type(value)]
    return {bool: "a boolean", int: "a number", float: "a number", str: "a string",
            list: "a list", dict: "an object"}.get(type(value), type(value).__name__)  # fmt: skip


def sorted_props(props: Sequence[str]) -> tuple[str, ...]:
    """Proposition names in ``PROPOSITIONS`` order (the order traces are stored in)."""
    return tuple(sorted(props, key=_PROP_ORDER.__getitem__))
