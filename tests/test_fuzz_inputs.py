"""Random bytes, random JSON and random formula text never give a traceback: the loaders and
the formula parser return a result or raise their one documented error (with a message)."""

import json

import pytest
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st

from ltl_torchrl.data.io import DatasetError, load_commands
from ltl_torchrl.ltl import LTLSyntaxError, parse

JSON = st.recursive(st.none() | st.booleans() | st.integers() | st.floats() | st.text(max_size=8),
                    lambda inner: st.lists(inner, max_size=4)
                    | st.dictionaries(st.sampled_from(["id", "sentence", "demos", "formula",
                                                       "class", "map", "actions", "trace"]),
                                      inner, max_size=5), max_leaves=12)
SETTINGS = settings(max_examples=60, deadline=None,
                    suppress_health_check=[HealthCheck.function_scoped_fixture])


def load_or_refuse(path):
    try:
        load_commands(path)
    except DatasetError as err:
        assert str(err)


@SETTINGS
@given(st.binary(max_size=200))
def test_random_bytes_are_loaded_or_refused_with_a_message(tmp_path, data):
    path = tmp_path / "random.jsonl"
    path.write_bytes(data)
    load_or_refuse(path)


@SETTINGS
@given(st.lists(JSON, min_size=1, max_size=3))
def test_random_json_lines_are_loaded_or_refused_with_a_message(tmp_path, objects):
    path = tmp_path / "random.jsonl"
    path.write_text("\n".join(json.dumps(o) for o in objects) + "\n")
    load_or_refuse(path)


@settings(max_examples=200, deadline=None)
@given(st.text(alphabet="FGUX!&|() apletrgfhousnd", max_size=40))
def test_random_formula_text_parses_or_is_one_syntax_error(text):
    try:
        parse(text)
    except LTLSyntaxError as err:
        assert str(err)


@pytest.mark.parametrize("text", ["(" * 600 + "apple" + ")" * 600, "apple & " * 5000 + "tree"])
def test_huge_formulas_are_one_syntax_error(text):
    with pytest.raises(LTLSyntaxError):
        parse(text)
