"""ltl_torchrl: grounded semantic parsing into LTL_f on TorchRL.

The five-minute library is :mod:`ltl_torchrl.api`, re-exported here and imported on first use
(so that ``import ltl_torchrl`` and the command lines' ``--help`` stay fast)::

    from ltl_torchrl import Parser, Planner, random_map
    result = Parser.load("supervised").parse("eventually take the apple")
    run = Planner.load().execute(result, random_map(result.formula, seed=0))
"""

from __future__ import annotations

from typing import TYPE_CHECKING, Any

if TYPE_CHECKING:
    from ltl_torchrl.api import Execution, Parser, ParseResult, Planner, random_map

__all__ = ["Execution", "ParseResult", "Parser", "Planner", "random_map"]
GYM_IDS = {"ltl_torchrl/Craft-v0": "ltl_torchrl.envs.gym:CraftGymEnv",
           "ltl_torchrl/CraftTask-v0": "ltl_torchrl.envs.gym:make_task_env"}
EPISODE_STEPS = 20  # the world's horizon (envs.world.HORIZON; the Gymnasium test checks it)


def _register_gymnasium() -> None:
    """Register :data:`GYM_IDS` by name, so ``gymnasium.make("ltl_torchrl/Craft-v0")`` works
    after ``import ltl_torchrl`` while nothing heavier than Gymnasium is imported."""
    try:
        import gymnasium
    except ImportError:  # pragma: no cover - gymnasium is a dependency
        return
    for env_id, entry_point in GYM_IDS.items():
        if env_id not in gymnasium.registry:
            gymnasium.register(id=env_id, entry_point=entry_point,
                               max_episode_steps=EPISODE_STEPS)


_register_gymnasium()


def __getattr__(name: str) -> Any:
    if name in __all__:
        from ltl_torchrl import api

        return getattr(api, name)
    raise AttributeError(f"module 'ltl_torchrl' has no attribute {name!r}")
