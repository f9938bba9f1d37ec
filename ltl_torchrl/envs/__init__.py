"""The Craft world (SPEC §2): batched torch rules, TorchRL envs, rendering, a Gymnasium env."""

from ltl_torchrl.envs.craft import CraftEnv
from ltl_torchrl.envs.maps import Map
from ltl_torchrl.envs.task import CraftTaskEnv

__all__ = ["CraftEnv", "CraftTaskEnv", "Map"]
