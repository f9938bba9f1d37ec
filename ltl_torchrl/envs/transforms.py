"""TorchRL transforms of the Craft task env: :class:`RewardShaping`, potential-based shaping of
``CraftTaskEnv``'s task reward, appended to the env as ``RewardSum`` or ``StepCounter`` are.
"""

from __future__ import annotations

import torch
from tensordict import TensorDictBase
from torch import Tensor
from torchrl.data.tensor_specs import Composite, Unbounded
from torchrl.envs.transforms import Transform

from ltl_torchrl.envs import world as W
from ltl_torchrl.envs.subgoals import TransitionTable, task_potential
from ltl_torchrl.ltl.symbols import ITEMS

#: Craft actions per unit of :func:`~ltl_torchrl.envs.subgoals.task_potential` in
#: ``form="value"`` (a subgoal ~ width + height = 14 cells away counts as 14 actions).
SUBGOAL_STEPS = float(W.ABSENT_DISTANCE)
SHAPING_FORMS = ("linear", "value")

_HELD_BITS = torch.tensor([1 << i for i in range(len(ITEMS))], dtype=torch.int64)


class RewardShaping(Transform):
    """Potential-based reward shaping of a :class:`~ltl_torchrl.envs.CraftTaskEnv`.

    The reward of each step becomes ``r + γ Φ(s') - Φ(s)`` with ``Φ(s') = 0`` when the step ends
    the episode (Ng et al. 1999: the optimal policies do not change; every episode's discounted
    return moves by the constant ``-Φ(s_0)``). ``Φ`` comes from
    :func:`~ltl_torchrl.envs.subgoals.task_potential`: the number of subgoal steps left in the
    task's automaton (over the abstract Craft of :func:`~ltl_torchrl.envs.subgoals.
    subgoal_distances`) plus the normalised distance to the nearest object of the next subgoal.
    The unshaped reward is written as ``task_reward`` (an observation, 0 after a reset), so
    that success can still be told apart.

    It reads the ``dfa_state`` and the ``("world", "inventory"/"distance")`` entries of the
    tensordicts before and after each step, and the subgoal rows of the base env's transition
    table (``env.table``, whose abstract search it switches on; cached at each reset, so a step
    only indexes its tensors). Any batch shape works.

    Args:
        coefficient: ``c`` (the ``env.shaping`` config value).
        gamma: ``γ``, the learner's discount (``env.shaping_gamma``). Default 0.9.
        world: include the distance-to-object term of ``Φ`` (``env.shaping_world``); ``False``:
            the automaton term only. Default ``True``.
        form: ``"linear"`` (default): ``Φ = -c · task_potential``; ``"value"``:
            ``Φ = c · γ ** (SUBGOAL_STEPS · task_potential)``, an estimate of the optimal value
            ``γ ** (steps to go)``: a step along a shortest abstract path then earns about 0
            and every other step less (no reward for idling, unlike ``linear``, whose
            ``(1 - γ) c · task_potential`` per idle step is paid back only at the end).
            ``env.shaping_form``.

    Example:
        >>> from torchrl.envs import TransformedEnv
        >>> from ltl_torchrl.envs import CraftTaskEnv
        >>> from ltl_torchrl.ltl import parse
        >>> env = TransformedEnv(CraftTaskEnv(formulas=[parse("F apple")], batch_size=[4], seed=0),
        ...                      RewardShaping(0.5, gamma=0.9))
        >>> td = env.rollout(5, break_when_any_done=False)
        >>> td["next", "task_reward"].shape == td["next", "reward"].shape
        True
    """

    def __init__(self, coefficient: float, gamma: float = 0.9, world: bool = True,
                 form: str = "linear"):
        if form not in SHAPING_FORMS:
            raise ValueError(f"RewardShaping: form must be 'linear' or 'value', got {form!r}")
        super().__init__(in_keys=["reward"], out_keys=["reward", "task_reward"])
        self.coefficient = float(coefficient)
        self.gamma = float(gamma)
        self.world = bool(world)
        self.form = form
        self._table: TransitionTable | None = None  # the parent's table(), cached by _reset

    def set_container(self, container) -> None:
        super().set_container(container)
        self._table = None  # a new parent: its table is fetched again

    def table(self) -> TransitionTable:
        """The transition table of the base env, with its subgoal rows switched on."""
        parent = self.parent
        env = getattr(parent, "base_env", parent)
        table = getattr(env, "table", None)
        if not isinstance(table, TransitionTable):
            raise RuntimeError("RewardShaping must be appended to a CraftTaskEnv (it reads the "
                               "env's transition table)")
        table.enable_potentials()
        return table

    def potential(self, tensordict: TensorDictBase) -> Tensor:
        """``Φ [n]`` float32 of the flattened rows of ``tensordict`` (its ``dfa_state`` and
        ``("world", "inventory"/"distance")`` entries)."""
        if self._table is None:  # no reset since the transform got its parent
            self._table = self.table()
        table = self._table  # its subgoals/targets are read now: steps may grow them
        state = tensordict.get("dfa_state").reshape(-1)
        inventory = tensordict.get(("world", "inventory")).reshape(state.shape[0], -1)
        distance = tensordict.get(("world", "distance")).reshape(state.shape[0], -1)
        held = (inventory > 0).to(torch.int64) @ _HELD_BITS.to(inventory.device)
        steps = table.subgoals[state, held]
        targets = table.targets[state, held] if self.world else None
        togo = task_potential(steps, targets, distance)
        if self.form == "value":
            return self.coefficient * self.gamma ** (SUBGOAL_STEPS * togo)
        return -self.coefficient * togo

    # ------------------------------------------------------------------ env hooks
    def _reset(self, tensordict: TensorDictBase, tensordict_reset: TensorDictBase
               ) -> TensorDictBase:
        self._table = self.table()  # the subgoal rows exist before the first step
        reward = self.parent.full_reward_spec[self.in_keys[0]]
        shape = (*tensordict_reset.batch_size, *reward.shape[len(self.parent.batch_size):])
        tensordict_reset.set(self.out_keys[1], torch.zeros(shape, dtype=reward.dtype,
                                                           device=tensordict_reset.device))
        return tensordict_reset

    def _step(self, tensordict: TensorDictBase, next_tensordict: TensorDictBase
              ) -> TensorDictBase:
        reward = next_tensordict.get(self.in_keys[0])
        done = next_tensordict.get("done").reshape(-1)
        before = self.potential(tensordict)
        after = torch.where(done, 0.0, self.potential(next_tensordict))
        shaped = reward.reshape(-1) + self.gamma * after - before
        next_tensordict.set(self.out_keys[1], reward)
        next_tensordict.set(self.out_keys[0], shaped.reshape(reward.shape))
        return next_tensordict

    def _call(self, next_tensordict: TensorDictBase) -> TensorDictBase:
        raise RuntimeError("RewardShaping needs the tensordicts before and after a step: it "
                           "runs in TransformedEnv.step (_step), not on a single tensordict")

    def forward(self, tensordict: TensorDictBase) -> TensorDictBase:
        return self._call(tensordict)

    # ------------------------------------------------------------------ specs
    def transform_reward_spec(self, reward_spec: Composite) -> Composite:
        """The shaped reward: the reward's shape and dtype, unbounded."""
        spec = reward_spec[self.in_keys[0]]
        reward_spec[self.in_keys[0]] = Unbounded(shape=spec.shape, dtype=spec.dtype,
                                                 device=spec.device)
        return reward_spec

    def transform_observation_spec(self, observation_spec: Composite) -> Composite:
        """Adds ``task_reward``, shaped as the reward."""
        spec = self.parent.full_reward_spec[self.in_keys[0]]
        observation_spec[self.out_keys[1]] = Unbounded(shape=spec.shape, dtype=spec.dtype,
                                                       device=spec.device)
        return observation_spec

    def __repr__(self) -> str:
        return (f"{type(self).__name__}(coefficient={self.coefficient}, gamma={self.gamma}, "
                f"world={self.world}, form={self.form!r})")
