"""Exec / Plan / Seq / Exact on hand-made cases (numbers worked out by hand in comments)."""

import pytest
import torch

from ltl_torchrl.data import Command, Demo
from ltl_torchrl.envs import Map
from ltl_torchrl.eval.metrics import (
    exact,
    executes,
    format_table,
    plan_episodes,
    plan_only,
    satisfies_true,
    score_predictions,
    seq_f1,
    spread,
)
from ltl_torchrl.eval.parser import random_predictions
from ltl_torchrl.ltl import parse
from ltl_torchrl.models import CompositionalPlanner

M = Map(agent=(3, 3), facing="up", objects={"apple": (2, 3), "flag": (5, 5)})
TAKE = Demo(map=M, actions=("use",), trace=((), ("apple", "closer_apple")))


def command(formula, cls, demos=(TAKE,), cid="c"):
    return Command(id=cid, sentence="take the apple", demos=tuple(demos),
                   formula=str(parse(formula)), cls=cls)


def test_exact_is_semantic():
    assert exact(parse("G F apple"), parse("F G apple"))  # LTL_f: both mean "at the last step"
    assert exact(parse("F (closer_apple U apple)"), parse("F apple"))
    assert exact(parse("apple & tree"), parse("tree & apple"))
    assert not exact(parse("F apple"), parse("G apple"))
    assert not exact(None, parse("F apple"))


def test_seq_f1_by_hand():
    # identical: P = R = 1
    assert seq_f1(parse("F apple"), parse("F apple")) == 1.0
    # [apple G F] vs [apple F G]: same multiset -> 1 (order does not count)
    assert seq_f1(parse("F G apple"), parse("G F apple")) == 1.0
    # [apple F] vs [apple F tree F &]: overlap 2, P = 2/2, R = 2/5, F1 = 2*0.4/1.4 = 4/7
    assert seq_f1(parse("F apple"), parse("F apple & F tree")) == pytest.approx(4 / 7)
    # [apple tree & F] vs [apple F tree F &]: overlap 4 (apple tree & F), P = 1, R = 4/5 -> 8/9
    assert seq_f1(parse("F (apple & tree)"), parse("F apple & F tree")) == pytest.approx(8 / 9)
    # [pear G] vs [apple F]: nothing shared
    assert seq_f1(parse("G pear"), parse("F apple")) == 0.0
    assert seq_f1(None, parse("F apple")) == 0.0


def test_exec_needs_every_demo_trace():
    assert executes(parse("F apple"), [TAKE.trace])
    assert executes(parse("F apple | F pear"), [TAKE.trace])
    assert not executes(parse("F apple & F flag"), [TAKE.trace])
    assert not executes(parse("F apple"), [TAKE.trace, ((), ("flag",))])
    assert satisfies_true(parse("F apple"), TAKE.trace)


def test_score_predictions_overall_and_per_class():
    cmds = [command("F apple", "guarantee", cid="a"), command("G F apple", "recurrence", cid="b"),
            command("F apple", "guarantee", cid="c")]
    preds = [parse("F apple"), parse("F G apple"), parse("F flag")]
    plan = [[True], [False], [False]]
    rep = score_predictions(cmds, preds, plan=plan)
    o = rep["overall"]
    assert o["n"] == 3 and o["n_envs"] == 3
    assert o["exact"] == pytest.approx(2 / 3)  # a (same), b (G F = F G)
    assert o["exec"] == pytest.approx(2 / 3)  # F flag rejects the take-the-apple trace
    assert o["seq"] == pytest.approx((1 + 1 + 0.5) / 3)  # c: [flag F] vs [apple F] -> 1/2
    assert o["plan"] == pytest.approx(1 / 3)
    g = rep["by_class"]["guarantee"]
    assert g["n"] == 2 and g["exact"] == 0.5 and g["plan"] == 0.5
    assert rep["by_class"]["recurrence"]["exact"] == 1.0
    table = format_table({"model": rep}, classes=True)
    assert "| model (n=3) | 66.7 | 33.3 | 83.3 | 66.7 |" in table
    assert "model · recurrence" in table
    # a missing prediction scores zero everywhere
    rep = score_predictions(cmds[:1], [None], plan=[[False]])
    assert rep["overall"] == {"n": 1, "exec": 0.0, "seq": 0.0, "exact": 0.0, "n_envs": 1,
                              "plan": 0.0}


def test_plan_runs_the_planner_on_the_prediction_and_checks_the_true_formula():
    torch.manual_seed(0)
    net = CompositionalPlanner()
    cmds = [command("F apple", "guarantee", demos=(TAKE, TAKE)), command("F flag", "guarantee")]
    preds = [parse("F apple"), None]
    plan = plan_episodes(net, preds, cmds)
    assert [len(p) for p in plan] == [2, 1] and plan[1] == [False]
    from ltl_torchrl.models import rollout

    run = rollout(net, [parse("F apple")] * 2, [M, M])
    assert plan[0] == [satisfies_true(parse("F apple"), t) for t in run["traces"]]


def test_plan_only_and_random_baseline():
    cmds = [command("F apple", "guarantee", demos=(TAKE, TAKE))]
    rep = plan_only(cmds, [[TAKE.trace, ((), ("flag",))]])
    assert rep["overall"]["plan"] == 0.5 and "exec" not in rep["overall"]
    preds = random_predictions(50, max_len=6, seed=0)
    assert all(p.size <= 6 for p in preds) and len(set(preds)) > 10
    assert random_predictions(5, seed=1) == random_predictions(5, seed=1)


def test_spread_over_runs():
    runs = [{"n": 10, "exec": 0.9, "exact": 0.1, "plan": 0.5},
            {"n": 10, "exec": 0.7, "exact": 0.3},  # no plan: left out of the spread
            {"n": 10, "exec": 0.8, "exact": 0.2, "plan": 0.4}]
    s = spread(runs)
    assert s["runs"] == 3 and "plan" not in s and "seq" not in s
    assert s["exec"]["mean"] == pytest.approx(0.8) and s["exec"]["sd"] == pytest.approx(0.1)
    assert (s["exact"]["min"], s["exact"]["max"]) == (0.1, 0.3)
    assert spread(runs[:1])["exec"]["sd"] == 0.0
    table = format_table({f"r{i}": {"overall": r} for i, r in enumerate(runs)}, runs=s)
    assert table.splitlines()[-1].startswith("| mean ± sd of 3 runs | 80.0 ± 10.0 | – |")
