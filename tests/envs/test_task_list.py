"""``TaskListEnv``: stored tasks replayed in order by row resets."""

import pytest
import torch

from ltl_torchrl.envs.maps import Map
from ltl_torchrl.envs.task_list import TaskListEnv
from ltl_torchrl.ltl import parse

APPLE = Map(agent=(3, 3), facing="down", objects={"apple": (1, 3)})
TREE = Map(agent=(3, 3), facing="down", objects={"tree": (5, 3), "apple": (1, 1)})


def test_each_reset_row_takes_the_next_task_cycling():
    formulas = [parse("F apple"), parse("F apple"), parse("F tree")]
    env = TaskListEnv([APPLE, TREE, TREE], formulas, ids=[7, 8, 9], batch_size=[2])
    td = env.reset()
    assert td["task"].tolist() == [7, 8]
    assert [env.formulas[i] for i in td["formula_id"].tolist()] == formulas[:2]
    assert not torch.equal(td["world", "grid"][0], td["world", "grid"][1])  # their own maps
    td["action"] = torch.tensor([1, 2])  # row 0 steps up, next to the apple; row 1 left
    td = env.step(td)["next"]
    assert td["task"].tolist() == [7, 8]  # carried by a step
    td["action"] = torch.tensor([4, 2])  # row 0 picks the apple up: done
    td = env.step(td)["next"]
    assert td["done"].reshape(-1).tolist() == [True, False]
    td["_reset"] = td["done"].clone()
    td = env.reset(td)
    assert td["task"].tolist() == [9, 8]  # row 0 took the third task, row 1 kept its own
    td["_reset"] = torch.ones_like(td["done"])
    assert env.reset(td)["task"].tolist() == [7, 8]  # the list starts again


def test_bad_task_lists_are_refused():
    with pytest.raises(ValueError, match="as many maps"):
        TaskListEnv([APPLE], [parse("F apple"), parse("F tree")])
    with pytest.raises(ValueError, match="at least one"):
        TaskListEnv([], [])
    env = TaskListEnv([APPLE], [parse("F apple")])
    with pytest.raises(ValueError, match="no maps or formulas"):
        env.reset(maps=[APPLE])
