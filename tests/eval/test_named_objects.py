"""The named-objects baseline: the disjunction of a formula's atoms, which accepts a
demonstration that walks straight to one of them and rejects one that reaches none."""

from ltl_torchrl.eval.metrics import executes
from ltl_torchrl.eval.parser import main, named_objects
from ltl_torchrl.ltl import parse


def test_named_objects_is_the_disjunction_of_the_atoms():
    assert named_objects(parse("G (tree | apple) & F flag")) == parse("apple | flag | tree")
    assert named_objects(parse("F G pear")) == parse("pear")


def test_named_objects_executes_a_walk_to_one_object_only():
    f = named_objects(parse("G flag & F house"))  # flag | house
    to_house = [("closer_house",), ("closer_house", "house")]
    wander = [("closer_house",), ("closer_tree",), ("tree",)]
    assert executes(f, [to_house]) and not executes(f, [wander])
    assert not executes(parse("G flag & F house"), [to_house])  # the truth asks for more


def test_objects_flag_is_exclusive(capsys):
    assert main(["--objects", "--truth", "--split", "x.jsonl"]) == 2
    assert "give one of" in capsys.readouterr().err
