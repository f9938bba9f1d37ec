"""tree_tensors: post-order node tables of formulas, padded and stacked."""

import random

import pytest
import torch
from _planner_trees import grounded, random_formula

from ltl_torchrl.envs.formula_tensors import NODE_VOCAB, formula_spec, tree_tensors
from ltl_torchrl.ltl.parser import parse


def ids(*tokens):
    return [NODE_VOCAB.index(t) for t in tokens]


def test_vocab_is_propositions_then_operators():
    assert len(NODE_VOCAB) == 19
    assert NODE_VOCAB[:6] == ("apple", "orange", "pear", "flag", "house", "tree")
    assert NODE_VOCAB[6] == "closer_apple"
    assert NODE_VOCAB[12:] == ("G", "F", "X", "!", "U", "&", "|")


def test_hand_example_structure():
    # G (apple | tree) & F flag  ->  post-order: apple tree | G flag F &
    td = tree_tensors([parse("G (apple | tree) & F flag"), parse("F apple")], max_nodes=8)
    assert td.batch_size == torch.Size([2])
    f = td["formula"]
    assert f["op"][0].tolist() == ids("apple", "tree", "|", "G", "flag", "F", "&") + [-1]
    assert f["children"][0].tolist() == [
        [-1, -1], [-1, -1], [0, 1], [2, -1], [-1, -1], [4, -1], [3, 5], [-1, -1]
    ]
    assert f["parent"][0].tolist() == [2, 2, 3, 6, 5, 6, -1, -1]
    assert f["height"][0].tolist() == [0, 0, 1, 2, 0, 1, 3, -1]
    assert f["num_nodes"].tolist() == [7, 2]
    assert f["op"][1].tolist() == ids("apple", "F") + [-1] * 6
    assert f["children"][1, :2].tolist() == [[-1, -1], [0, -1]]
    assert f["parent"][1].tolist() == [1, -1] + [-1] * 6
    assert f["height"][1].tolist() == [0, 1] + [-1] * 6
    for k in ("op", "children", "parent", "height", "num_nodes"):
        assert f[k].dtype == torch.int64


def test_grounded_until_chain():
    # (closer_apple U apple) U tree: U is a binary node with both children set
    td = tree_tensors([parse("(closer_apple U apple) U tree")], max_nodes=5)
    f = td["formula"]
    assert f["op"][0].tolist() == ids("closer_apple", "apple", "U", "tree", "U")
    assert f["children"][0].tolist() == [[-1, -1], [-1, -1], [0, 1], [-1, -1], [2, 3]]
    assert f["parent"][0].tolist() == [2, 2, 4, 4, -1]
    assert f["height"][0].tolist() == [0, 0, 1, 0, 2]


def test_post_order_is_rpn_and_invariants():
    rng = random.Random(0)
    forms = [grounded(random_formula(rng, 4)) for _ in range(50)]
    m = max(f.size for f in forms)
    f = tree_tensors(forms, max_nodes=m)["formula"]
    for i, form in enumerate(forms):
        n = f["num_nodes"][i].item()
        assert [NODE_VOCAB[t] for t in f["op"][i, :n].tolist()] == form.rpn()
        assert (f["op"][i, n:] == -1).all() and (f["height"][i, n:] == -1).all()
        assert f["parent"][i, n - 1] == -1  # root last
        for j in range(n):
            for c in f["children"][i, j].tolist():
                if c >= 0:
                    assert c < j and f["parent"][i, c] == j
                    assert f["height"][i, j] > f["height"][i, c]


def test_too_many_nodes_names_the_formula():
    big = parse("G (apple | tree) & F flag")
    with pytest.raises(ValueError, match=r"G \(apple \| tree\) & F flag.*7 nodes.*max_nodes=6"):
        tree_tensors([parse("F apple"), big], max_nodes=6)


def test_constants_are_rejected():
    from ltl_torchrl.ltl.formula import Formula

    with pytest.raises(ValueError, match="not a planner node type"):
        tree_tensors([Formula("F", (Formula("true"),))], max_nodes=4)


def test_spec_matches_tensors():
    td = tree_tensors([parse("F apple"), parse("apple U tree")], max_nodes=4)
    spec = formula_spec(4, batch_size=(2,))
    assert spec.is_in(td)
