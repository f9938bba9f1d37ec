"""A Gymnasium view of one Craft world, registered as ``ltl_torchrl/Craft-v0`` (optionally under
``formula=``) and ``ltl_torchrl/CraftTask-v0`` (``formula=`` required).

It drives a one-row :class:`~ltl_torchrl.envs.CraftEnv` (or
:class:`~ltl_torchrl.envs.CraftTaskEnv` when a formula is given), so the rules and the task
logic are the very same code as the batched envs'. Both ids have ``max_episode_steps`` = the
horizon (20; with ``horizon=H`` pass ``max_episode_steps=H`` too).

Examples:
    >>> import gymnasium
    >>> import ltl_torchrl  # registers the ids
    >>> env = gymnasium.make("ltl_torchrl/Craft-v0")
    >>> obs, info = env.reset(seed=0)
    >>> sorted(obs)
    ['facing', 'inventory', 'propositions', 'window']
    >>> obs, reward, terminated, truncated, info = env.step(4)
"""

from __future__ import annotations

from typing import Any

import gymnasium
import numpy as np
import torch
from gymnasium import spaces

from ltl_torchrl.envs import world as W
from ltl_torchrl.envs.craft import CraftEnv
from ltl_torchrl.envs.maps import Map
from ltl_torchrl.envs.render import render_rgb, render_text
from ltl_torchrl.envs.task import CraftTaskEnv
from ltl_torchrl.ltl import Formula, parse
from ltl_torchrl.ltl.symbols import ACTIONS, PROPOSITIONS

ENV_ID = "ltl_torchrl/Craft-v0"
TASK_ENV_ID = "ltl_torchrl/CraftTask-v0"


class CraftGymEnv(gymnasium.Env):
    """One Craft world with the Gymnasium API.

    Args:
        formula (Formula or str, optional): the task (parsed if a string). Without one, the
            reward is 0 and episodes end by truncation at the horizon; with one, the rules of
            :class:`~ltl_torchrl.envs.CraftTaskEnv` apply (+1 success, -1 failure).
        render_mode (str, optional): ``"rgb_array"`` or ``"ansi"``.
        **kwargs: passed to the underlying TorchRL env (``horizon``, ``place_prob``,
            ``ground``, ...).

    Observations are a ``Dict`` of ``window [8,5,5]``, ``inventory [3]``, ``facing [4]``
    (float32) and ``propositions [12]`` (int8, ``PROPOSITIONS`` order); actions are
    ``Discrete(5)`` over ``ACTIONS``. ``reset(options={"map": Map, "formula": Formula})``
    starts from a stored map and/or another formula. ``info`` holds the true propositions'
    names and the current :class:`Map`.

    A task's failure at the horizon (still undecided there) is ``truncated``, not
    ``terminated``: the episode was cut short, the task not proven impossible.
    ``step`` raises ``ValueError`` for anything but an int in ``action_space`` (``bool`` too).
    """

    metadata = {"render_modes": ["rgb_array", "ansi"], "render_fps": 4}

    def __init__(self, formula: Formula | str | None = None, render_mode: str | None = None,
                 **kwargs):
        if render_mode is not None and render_mode not in self.metadata["render_modes"]:
            raise ValueError(f"render_mode must be one of {self.metadata['render_modes']}")
        self.render_mode = render_mode
        if isinstance(formula, str):
            formula = parse(formula)
        self.formula = formula
        if formula is None:
            self._env = CraftEnv(batch_size=[1], **kwargs)
        else:
            self._env = CraftTaskEnv(formulas=[formula], batch_size=[1], **kwargs)
        view = (W.N_CHANNELS, W.VIEW, W.VIEW)
        self.observation_space = spaces.Dict(
            window=spaces.Box(0.0, 1.0, view, dtype=np.float32),
            inventory=spaces.Box(0.0, 1.0, (W.N_ITEMS,), dtype=np.float32),  # one per kind
            facing=spaces.Box(0.0, 1.0, (len(W.FACINGS),), dtype=np.float32),
            propositions=spaces.MultiBinary(W.N_PROPOSITIONS),
        )
        self.action_space = spaces.Discrete(len(ACTIONS))
        self._td = None

    def _observation(self) -> dict[str, np.ndarray]:
        td = self._td
        return {
            "window": td["window"][0].numpy(),
            "inventory": td["inventory"][0].numpy(),
            "facing": td["facing"][0].numpy(),
            "propositions": td["propositions"][0].numpy().astype(np.int8),
        }

    def _info(self) -> dict[str, Any]:
        props = self._td["propositions"][0].tolist()
        return {
            "propositions": [p for p, v in zip(PROPOSITIONS, props, strict=True) if v],
            "map": CraftEnv.maps(self._td)[0],
        }

    def reset(self, *, seed: int | None = None, options: dict | None = None):
        super().reset(seed=seed)
        if seed is not None:
            self._env.set_seed(seed)
        options = options or {}
        kwargs = {}
        if options.get("map") is not None:
            m = options["map"]
            kwargs["maps"] = [m if isinstance(m, Map) else Map.from_json(m)]
        if options.get("formula") is not None:
            if self.formula is None:
                raise ValueError("this env has no task; make it with a formula")
            f = options["formula"]
            kwargs["formulas"] = [parse(f) if isinstance(f, str) else f]
        self._td = self._env.reset(**kwargs)
        return self._observation(), self._info()

    def step(self, action):
        if self._td is None:
            raise RuntimeError("call reset() before step()")
        if isinstance(action, bool) or not self.action_space.contains(action):
            raise ValueError(f"action must be an int in 0..{len(ACTIONS) - 1} (ACTIONS: "
                             f"{', '.join(ACTIONS)}), got {action!r}")
        self._td["action"] = torch.tensor([int(action)])
        td = self._env.step(self._td)
        self._td = td["next"]
        reward = float(self._td["reward"])
        truncated = bool(self._td["truncated"])
        terminated = bool(self._td["terminated"]) and not truncated
        return self._observation(), reward, terminated, truncated, self._info()

    def render(self):
        if self._td is None or self.render_mode is None:
            return None
        if self.render_mode == "ansi":
            return render_text(self._td)
        return render_rgb(self._td)


def make_task_env(formula: Formula | str | None = None, render_mode: str | None = None,
                  **kwargs) -> CraftGymEnv:
    """The entry point of ``ltl_torchrl/CraftTask-v0``: a :class:`CraftGymEnv` under
    ``formula``, which must be given (``Craft-v0`` without one is the plain world)."""
    if formula is None:
        raise ValueError(f"{TASK_ENV_ID} needs formula=... (a Formula or its text)")
    return CraftGymEnv(formula, render_mode, **kwargs)
