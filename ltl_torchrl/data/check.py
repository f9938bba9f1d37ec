"""Check a stored dataset against the world rules: re-simulate its demonstrations and test
their acceptance (``python -m ltl_torchrl.data check``)."""

from __future__ import annotations

from ltl_torchrl.ltl import accepts_cached, ground, parse

from .io import DatasetError, Demo, dumps, read_commands
from .replay import replay_actions, replay_many


def replay(demo: Demo) -> list[list[str]]:
    """Re-simulate ``demo`` (its map and actions) and return its trace; compare it with
    ``demo.trace`` to check a stored demonstration."""
    return replay_actions(demo.map, demo.actions)


def check_file(path: str, require_formula: bool = False) -> dict:
    """Validate a dataset file, re-simulate every demo, and check acceptance.

    Raises :class:`~ltl_torchrl.data.io.DatasetError` (file, line, field) for a file without
    commands, and at the first line that does not load, repeats an earlier command (its id, or
    all but its id), whose stored trace differs from the replay, or whose trace does not
    satisfy its grounded formula. Returns counts: ``commands``, ``demos``, ``with_formula``
    and ``satisfied_at_start`` (demos whose formula already holds at step 0; allowed in
    user files, never produced by the generator).
    """
    entries = read_commands(path, require_formula)
    if not entries:
        raise DatasetError(path, 1, "file", "no command (the file is empty)")
    first: dict[str, int] = {}
    for number, c in entries:
        key = dumps({**c.to_json(), "id": None})
        if key in first:
            raise DatasetError(path, number, "line", f"repeats the command of line {first[key]}")
        first[key] = number
    demos = [(number, c, j, d) for number, c in entries for j, d in enumerate(c.demos)]
    traces = replay_many([d.map for *_, d in demos], [d.actions for *_, d in demos])
    at_start = 0
    for (number, c, j, d), trace in zip(demos, traces, strict=True):
        for t, (stored, replayed) in enumerate(zip(d.trace, trace, strict=True)):
            if list(stored) != replayed:
                raise DatasetError(
                    path, number, f"demos[{j}].trace[{t}]",
                    f"stored {list(stored)} but the replay gives {replayed}",
                )  # fmt: skip
        if c.formula is not None:
            grounded = ground(parse(c.formula))
            if not accepts_cached(grounded, trace):
                raise DatasetError(
                    path, number, f"demos[{j}]",
                    f"the trace does not satisfy the grounded formula of {c.formula!r}",
                )  # fmt: skip
            at_start += accepts_cached(grounded, trace[:1])
    return {
        "commands": len(entries),
        "demos": len(demos),
        "with_formula": sum(c.formula is not None for _, c in entries),
        "satisfied_at_start": at_start,
    }
