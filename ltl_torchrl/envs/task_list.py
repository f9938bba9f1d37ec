"""``TaskListEnv``: :class:`~ltl_torchrl.envs.CraftTaskEnv` replaying a fixed list of tasks, so
that a collector executes stored (map, formula) pairs (DAgger, docs/spec.md §4.4)."""

from __future__ import annotations

from collections.abc import Sequence

import torch
from tensordict import TensorDictBase
from torchrl.data.tensor_specs import Unbounded

from ltl_torchrl.envs.maps import Map
from ltl_torchrl.envs.task import CraftTaskEnv
from ltl_torchrl.ltl import Formula


class TaskListEnv(CraftTaskEnv):
    """A :class:`CraftTaskEnv` whose every row reset takes the next (map, formula) pair of a
    list, in order and cycling, and whose ``task`` entry names the pair.

    Args:
        maps, formulas: the tasks, one map and one formula each.

    Keyword Args:
        ids (sequence of int, optional): the ``task`` value of each pair (default
            ``0..n-1``); a worker given every ``W``-th task of a list keeps the list's ids.
        **kwargs: :class:`CraftTaskEnv` arguments (``ground``, ``batch_size``, ``horizon``, ...).

    Examples:
        >>> from ltl_torchrl.ltl import parse
        >>> m = Map(agent=(3, 3), facing="down", objects={"apple": (1, 3)})
        >>> env = TaskListEnv([m, m, m], [parse("F apple")] * 3, ids=[4, 5, 6], batch_size=[2])
        >>> env.reset()["task"].tolist()
        [4, 5]
    """

    def __init__(self, maps: Sequence[Map], formulas: Sequence[Formula], *,
                 ids: Sequence[int] | None = None, **kwargs):
        ids = range(len(maps)) if ids is None else ids
        if not maps or not len(maps) == len(formulas) == len(ids):
            raise ValueError(f"TaskListEnv needs as many maps ({len(maps)}), formulas "
                             f"({len(formulas)}) and ids ({len(ids)}), at least one")
        self.tasks = list(zip(maps, formulas, ids, strict=True))
        self._next = 0  # the next task a reset row takes
        super().__init__(**kwargs)

    def _make_specs(self) -> None:
        super()._make_specs()
        self.full_observation_spec["task"] = Unbounded(
            shape=self.batch_size, dtype=torch.int64, device=self.device)

    def _reset(self, tensordict: TensorDictBase | None = None, **kwargs) -> TensorDictBase:
        if kwargs.get("maps") is not None or kwargs.get("formulas") is not None:
            raise ValueError("TaskListEnv takes its tasks from its list: no maps or formulas")
        batch, rows = self._reset_rows(tensordict, None)
        k = batch.numel() if rows is None else rows.numel()
        picked = [self.tasks[(self._next + j) % len(self.tasks)] for j in range(k)]
        self._next += k
        maps, formulas, ids = zip(*picked, strict=True)
        out = super()._reset(tensordict, maps=list(maps), formulas=list(formulas))
        task = torch.tensor(ids, dtype=torch.int64, device=self.device)
        if rows is not None:
            before = tensordict.get("task", None)
            full = (torch.full((batch.numel(),), -1, dtype=torch.int64, device=self.device)
                    if before is None else before.reshape(-1).clone())
            task = full.index_copy(0, rows.to(self.device), task)
        return out.set("task", task.reshape(batch))

    def _step(self, tensordict: TensorDictBase) -> TensorDictBase:
        return super()._step(tensordict).set("task", tensordict.get("task"))
