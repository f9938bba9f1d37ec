"""The Craft world (docs/spec.md §2): batched torch rules, TorchRL envs, rendering, a Gymnasium env.

- :mod:`.world` — the rules as batched torch functions (each rule once); :mod:`.layout` — map
  sampling; :mod:`.memory` — the cells seen so far; :mod:`.actions` — action checks and names.
- :class:`CraftEnv` — the stateless batched TorchRL env (its specs and tensordict conversions in
  :mod:`.tensordicts`); :class:`Map` — a stored start state.
- :class:`CraftTaskEnv` — CraftEnv under an LTL_f formula (rewards, termination);
  :class:`~.transforms.RewardShaping` — its potential-based reward shaping, a TorchRL transform.
- :mod:`.render` — RGB and text pictures; :mod:`.gym` — ``ltl_torchrl/Craft-v0`` and
  ``ltl_torchrl/CraftTask-v0``.
"""

from ltl_torchrl.envs.craft import CraftEnv
from ltl_torchrl.envs.gym import CraftGymEnv
from ltl_torchrl.envs.maps import Map
from ltl_torchrl.envs.render import render_rgb, render_text
from ltl_torchrl.envs.task import CraftTaskEnv

__all__ = ["CraftEnv", "CraftGymEnv", "CraftTaskEnv", "Map", "render_rgb", "render_text"]
