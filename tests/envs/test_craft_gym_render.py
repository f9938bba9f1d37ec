"""The Gymnasium env (ltl_torchrl/Craft-v0) and the RGB / text renderings."""

import gymnasium
import numpy as np
import pytest
import torch
from gymnasium.utils.env_checker import check_env

import ltl_torchrl.envs  # noqa: F401  (registers the id)
from ltl_torchrl.envs import CraftEnv, Map, render_rgb, render_text
from ltl_torchrl.envs.render import AGENT, COLOURS
from ltl_torchrl.envs.world import HORIZON
from ltl_torchrl.ltl.symbols import ACTIONS


@pytest.mark.parametrize(
    "kwargs", [{}, {"render_mode": "rgb_array"}, {"formula": "F apple", "render_mode": "ansi"}]
)
def test_env_checker(kwargs):
    env = gymnasium.make("ltl_torchrl/Craft-v0", **kwargs)
    check_env(env.unwrapped)


def test_gym_episode_from_a_map_with_a_task():
    env = gymnasium.make("ltl_torchrl/Craft-v0", formula="F apple")
    m = Map(agent=(3, 3), facing="down", objects={"apple": (1, 3)})
    obs, info = env.reset(seed=0, options={"map": m})
    assert info["map"] == m and obs["propositions"].dtype == np.int8
    _, r, term, trunc, info = env.step(ACTIONS.index("up"))
    assert (r, term, trunc) == (0.0, False, False) and info["propositions"] == ["closer_apple"]
    _, r, term, trunc, _ = env.step(ACTIONS.index("use"))
    assert (r, term, trunc) == (1.0, True, False)


def test_task_id_horizon_and_time_outs():
    """``CraftTask-v0`` needs a formula; both ids stop at the horizon; a task still open at the
    horizon is truncated (a time-out), not terminated."""
    with pytest.raises(ValueError, match="needs formula="):
        gymnasium.make("ltl_torchrl/CraftTask-v0")
    env = gymnasium.make("ltl_torchrl/CraftTask-v0", formula="F apple")
    check_env(env.unwrapped)
    assert env.spec.max_episode_steps == gymnasium.spec("ltl_torchrl/Craft-v0").max_episode_steps
    assert env.spec.max_episode_steps == HORIZON == 20
    env.reset(options={"map": Map(agent=(0, 0), facing="up", objects={"apple": (6, 6)})})
    steps = [env.step(ACTIONS.index("use"))[1:4] for _ in range(20)]
    assert steps[:-1] == [(0.0, False, False)] * 19 and steps[-1] == (-1.0, False, True)


def test_gym_plain_env_truncates():
    env = gymnasium.make("ltl_torchrl/Craft-v0")
    env.reset(seed=1)
    for t in range(20):
        _, r, term, trunc, _ = env.step(4)
        assert r == 0.0 and not term and trunc == (t == 19)


def test_render_text():
    m = Map(agent=(3, 3), facing="left",
            objects={"apple": (0, 0), "orange": (0, 1), "pear": (0, 2), "flag": (6, 4),
                     "house": (6, 5), "tree": (6, 6)})
    assert render_text(m) == "aop....\n.......\n.......\n...<...\n.......\n.......\n....FHT"
    env = CraftEnv()
    td = env.reset(maps=[Map(agent=(3, 3), facing="right", objects={"pear": (3, 4)})])
    td["action"] = torch.tensor([ACTIONS.index("use")])
    td = env.step(td)["next"]
    assert render_text(td).splitlines()[-1] == "held: pearx1"


def test_render_rgb():
    m = Map(agent=(3, 3), facing="up", objects={"apple": (1, 3), "tree": (5, 5)})
    img = render_rgb(m, cell=20)
    assert img.dtype == np.uint8 and img.shape == (7 * 20 + 10, 7 * 20, 3)
    assert tuple(img[5 * 20 + 10, 5 * 20 + 10]) == COLOURS["tree"]
    assert tuple(img[1 * 20 + 10, 3 * 20 + 10]) == COLOURS["apple"]
    assert tuple(img[3 * 20 + 4, 3 * 20 + 4]) == AGENT
    down = render_rgb(Map(agent=(3, 3), facing="down", objects=m.objects), cell=20)
    assert not np.array_equal(img, down)  # the facing marker differs


def test_import_ltl_torchrl_registers_the_ids_without_torch():
    import subprocess
    import sys

    from ltl_torchrl import EPISODE_STEPS

    code = ("import sys, gymnasium, ltl_torchrl; print('torch' in sys.modules, "
            "gymnasium.spec('ltl_torchrl/Craft-v0').max_episode_steps, "
            "gymnasium.spec('ltl_torchrl/CraftTask-v0').max_episode_steps)")
    out = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True,
                         check=True).stdout.split()
    assert out == ["False", "20", "20"] and EPISODE_STEPS == HORIZON
