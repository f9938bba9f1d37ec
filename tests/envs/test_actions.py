"""Actions enter the Craft envs through one check (envs/actions.py): exactly one of ``ACTIONS``
runs, anything else is a ``ValueError`` (never ``use``, never a reward, never a traceback)."""

import gymnasium
import numpy as np
import pytest
import torch
from hypothesis import event, given, settings
from hypothesis import strategies as st
from hypothesis.extra import numpy as hnp

import ltl_torchrl.envs  # noqa: F401  (registers the Gymnasium ids)
from ltl_torchrl.envs import CraftEnv, CraftTaskEnv, Map
from ltl_torchrl.envs.actions import INTEGER_DTYPES
from ltl_torchrl.ltl import parse
from ltl_torchrl.ltl.symbols import ACTIONS

USE = ACTIONS.index("use")
PEAR_AHEAD = Map(agent=(0, 5), facing="left", objects={"pear": (0, 4)})  # `use` takes it


def task_env(one_hot: bool = False, rows: int = 1):
    """``F pear`` with the pear in front of the robot (``use`` pays +1), reset on ``rows`` rows."""
    env = CraftTaskEnv(formulas=[parse("F pear")], batch_size=[rows], one_hot_actions=one_hot)
    return env, env.reset(maps=[PEAR_AHEAD] * rows)


@pytest.mark.parametrize("action", [
    torch.tensor([5]), torch.tensor([4.9]), torch.tensor([255], dtype=torch.uint8),
    torch.tensor([-1]), torch.tensor([True]), torch.tensor([[4, 4]]),
])
def test_invalid_indices_raise_instead_of_running_as_use(action):
    env, td = task_env()
    td["action"] = torch.tensor([USE])
    assert env.step(td.clone())["next", "reward"].item() == 1.0  # the real `use` pays
    td = td.exclude("action")
    td["action"] = action
    with pytest.raises(ValueError, match=r"CraftTaskEnv\.step: action"):
        env.step(td)


@pytest.mark.parametrize("action", [
    [[0.3, 0.7, 0.0, 0.0, 0.0]], [[0, 0, 0, 0, 0]], [[0, 1, 0, 0, 1]], [[0, 0, 0, 0, 2]],
    [[0.0, 0.0, 0.0, 0.0, float("nan")]],
])
def test_soft_empty_or_double_one_hots_raise(action):
    env, td = task_env(one_hot=True)
    td["action"] = torch.tensor(action)
    with pytest.raises(ValueError, match="not a one-hot"):
        env.step(td)


@pytest.mark.parametrize("dtype", [torch.bool, torch.uint8, torch.int64, torch.float32])
def test_exact_one_hots_of_any_plain_dtype_run(dtype):
    env, td = task_env(one_hot=True)
    td["action"] = torch.nn.functional.one_hot(torch.tensor([USE]), 5).to(dtype)
    assert env.step(td)["next", "reward"].item() == 1.0


def test_missing_action_and_a_trailing_unit_dim():
    env = CraftEnv()
    td = env.reset(maps=[PEAR_AHEAD])
    with pytest.raises(ValueError, match="no 'action' tensor"):
        env.step(td)
    td["action"] = torch.tensor([[USE]])  # [*B, 1]: what some policies emit
    assert env.step(td)["next", "inventory"].tolist() == [[0.0, 0.0, 1.0]]


@pytest.mark.parametrize("action", [5, "1", True, -1, None, 1.0, np.float32(2), np.array([1])])
def test_gym_step_refuses_anything_but_an_action_index(action):
    env = gymnasium.make("ltl_torchrl/CraftTask-v0", formula="F pear")
    env.reset(seed=0, options={"map": PEAR_AHEAD})
    with pytest.raises(ValueError, match="action must be an int in 0..4"):
        env.step(action)
    assert env.step(np.int64(USE))[1:3] == (1.0, True)


# ---- property: no action tensor runs unless it is exactly an action -------------------------

DTYPES = [np.bool_, np.uint8, np.int8, np.int16, np.int32, np.int64, np.uint16, np.uint32,
          np.uint64, np.float16, np.float32, np.float64, np.complex64]
SPECIAL = [0.0, 1.0, 2.0, 4.0, 5.0, 0.5, -1.0, 4.875, float("nan"), float("inf")]


@st.composite
def actions(draw, rows: int = 2):
    """A random numpy array shaped ``[rows, *rest]`` (TensorDict refuses other leading dims)."""
    dtype = np.dtype(draw(st.sampled_from(DTYPES)))
    rest = draw(st.sampled_from([(), (1,), (5,)]) | hnp.array_shapes(min_dims=0, max_dims=2,
                                                                         max_side=6))
    if dtype.kind == "b":
        elements = st.booleans()
    elif dtype.kind in "iu":
        info = np.iinfo(dtype)
        elements = st.integers(max(info.min, -1), 6) | st.integers(info.min, info.max)
    elif dtype.kind == "f":
        elements = st.sampled_from(SPECIAL) | hnp.from_dtype(dtype)
    else:
        elements = hnp.from_dtype(dtype)
    return draw(hnp.arrays(dtype, (rows, *rest), elements=elements))


def exact_rows(a: np.ndarray, one_hot: bool) -> list[int] | None:
    """The action indices ``a`` stands for, or ``None`` when it is not exactly actions."""
    dtype = torch.from_numpy(a).dtype
    if one_hot:
        plain = dtype == torch.bool or dtype in INTEGER_DTYPES or dtype.is_floating_point
        if not plain or a.shape != (2, 5):
            return None
        ok = ((a == 0) | (a == 1)).all(-1) & ((a == 1).sum(-1) == 1)
        return a.argmax(-1).tolist() if ok.all() else None
    if dtype not in INTEGER_DTYPES or a.shape not in ((2,), (2, 1)):
        return None
    rows = a.reshape(2).astype(np.int64)
    return rows.tolist() if ((rows >= 0) & (rows < 5)).all() else None


ENVS = {one_hot: task_env(one_hot, rows=2) for one_hot in (False, True)}


@settings(max_examples=300, deadline=None)
@given(a=actions(), one_hot=st.booleans())
def test_random_action_tensors_run_exactly_or_raise_value_error(a, one_hot):
    env, start = ENVS[one_hot]
    td = start.clone()
    td["action"] = torch.from_numpy(a.copy())
    expected = exact_rows(a, one_hot)
    event("runs" if expected is not None else "raises")
    if expected is None:
        with pytest.raises(ValueError):
            env.step(td)
        return
    reward = env.step(td)["next", "reward"].flatten().tolist()
    assert reward == [1.0 if i == USE else 0.0 for i in expected]


GYM = gymnasium.make("ltl_torchrl/CraftTask-v0", formula="F pear")


def gym_index(a) -> int | None:
    """The index ``a`` stands for in ``Discrete(5)`` (ints, numpy ints that cast to int64)."""
    if isinstance(a, bool):
        return None
    if isinstance(a, int):
        return a if 0 <= a < 5 else None
    if (isinstance(a, np.generic | np.ndarray) and a.shape == () and a.dtype.kind in "iu"
            and np.can_cast(a.dtype, np.int64)):
        return int(a) if 0 <= int(a) < 5 else None
    return None


@settings(max_examples=150, deadline=None)
@given(a=st.one_of(st.integers(-3, 300), st.booleans(), st.none(), st.floats(),
                   st.text(max_size=2), actions(rows=1).map(lambda x: x.reshape(-1)[0]),
                   actions(rows=1)))
def test_random_gym_actions_run_exactly_or_raise_value_error(a):
    GYM.reset(seed=0, options={"map": PEAR_AHEAD})
    expected = gym_index(a)
    event("runs" if expected is not None else "raises")
    if expected is None:
        with pytest.raises(ValueError):
            GYM.step(a)
        return
    assert GYM.step(a)[1] == (1.0 if expected == USE else 0.0)
