"""``CraftEnv``: the batched, stateless TorchRL env of the Craft world (docs/spec.md §2); the
specs and tensordict conversions it shares with ``CraftTaskEnv`` are in :mod:`.tensordicts`."""

from __future__ import annotations

from collections.abc import Sequence

import torch
from tensordict import TensorDictBase
from torchrl.envs.common import EnvBase

from ltl_torchrl.envs import world as W
from ltl_torchrl.envs.actions import action_rows
from ltl_torchrl.envs.layout import sample
from ltl_torchrl.envs.maps import Map, layout_to_maps, maps_to_layout
from ltl_torchrl.envs.memory import recall, see
from ltl_torchrl.envs.tensordicts import (
    craft_specs,
    flat_rows,
    merge_rows,
    set_not_done,
    step_entries,
    to_tensordict,
    world_from_tensordict,
)
from ltl_torchrl.ltl.symbols import BASE_ATOMS


class CraftEnv(EnvBase):
    """The 7x7 Craft world of Wang et al. (2020), batched and stateless.

    The robot moves (``down up left right``; a move sets the facing and fails into an object
    or off the map) and ``use``\\ s the faced cell (an item goes into the inventory; landmarks
    stay). The 12 propositions (``apple ... tree``, ``closer_apple ... closer_tree``, in
    ``PROPOSITIONS`` order) are observed at every step. The plain env has reward 0 and ends by
    truncation at the horizon; :class:`~ltl_torchrl.envs.task.CraftTaskEnv` adds a formula.

    Keyword Args:
        batch_size (int or sequence of int, optional): number of worlds, ``[N]``. Default
            ``()``: since the env is stateless (``batch_locked=False``), a ``()``-sized env runs
            whatever batch the input tensordict (or ``reset(maps=...)``) has.
        device (torch.device, optional): device of the world tensors. Default CPU.
        horizon (int, optional): steps per episode (truncation). Default 20.
        place_prob (float, optional): probability of placing each object that a reset does not
            require. Default 0.3.
        one_hot_actions (bool, optional): ``True`` for a ``OneHot(5)`` action spec (bool
            samples are cast before use); ``False`` (default) for ``Categorical(5)``, an
            ``int64 [*B]`` action index into ``ACTIONS = (down, up, left, right, use)``.
        seed (int, optional): seed of the map sampler (``torch.Generator``).
        memory (bool, optional): also observe ``memory``, every cell seen since the reset,
            centred on the robot (:func:`~ltl_torchrl.envs.memory.recall`), and carry the
            ``seen`` cells as state. Default ``False`` (the observation of docs/spec.md §2.6).

    TensorDict keys (``B`` the batch shape):

    ================================  ==========================  =================================
    key                               shape, dtype                meaning
    ================================  ==========================  =================================
    ``window``                        ``[*B, 8, 5, 5]`` float32   5x5 view centred on the robot;
                                                                  channel 0 empty, 1..6 objects in
                                                                  ``BASE_ATOMS`` order, 7 off-map
    ``inventory``                     ``[*B, 3]`` float32         count held per item
    ``facing``                        ``[*B, 4]`` float32         one-hot, ``FACINGS`` order
    ``propositions``                  ``[*B, 12]`` bool           ``PROPOSITIONS`` order
    ``memory`` (``memory=True``)      ``[*B, 8, 13, 13]`` float   the window's channels for every
                                                                  cell seen so far, robot at
                                                                  (6, 6); zeros where never seen
    ``seen`` (``memory=True``)        ``[*B, 11, 11]`` bool       cells of the map and its 2-cell
                                                                  off-map ring seen so far
    ``("world", "grid")``             ``[*B, 7, 7]`` int64        object ids (0 empty)
    ``("world", "agent")``            ``[*B, 2]`` int64           robot (row, col)
    ``("world", "facing")``           ``[*B]`` int64              index into ``FACINGS``
    ``("world", "inventory")``        ``[*B, 3]`` int64           counts
    ``("world", "distance")``         ``[*B, 6]`` int64           distances at the last step
    ``("world", "closer")``           ``[*B, 6]`` bool            ``closer_*`` at the last step
    ``("world", "steps")``            ``[*B]`` int64              steps since the reset
    ``action``                        ``[*B]`` int64 (or          index into ``ACTIONS`` (any
                                      ``[*B, 5]`` bool one-hot)   other value: ``ValueError``)
    ``reward``                        ``[*B, 1]`` float32         always 0 here
    ``done/terminated/truncated``     ``[*B, 1]`` bool            truncated at the horizon
    ================================  ==========================  =================================

    The ``world`` entries are the whole state (``state_spec``): ``_step`` is a pure function
    of them and the action, so a tensordict is a snapshot that can be stepped again.

    Resets:
        - ``env.reset()`` samples maps: every object with probability ``place_prob``, at most
          one per kind, on cells with at most 2 occupied 4-neighbours; a random empty start cell
          and facing. ``env.reset(required=mask)`` (bool ``[*B, 6]``, ``BASE_ATOMS`` order)
          always places the marked objects.
        - ``env.reset(maps=[Map, ...])`` starts from stored maps (one per row, or one per
          reset row); ``env.reset(td, set_state=True)`` starts from the
          ``("world", "grid"/"agent"/"facing"[/"inventory"])`` entries of ``td``.
        - A ``"_reset"`` mask resets only the marked rows; the other rows are returned as they
          were in the input (when the input carries no world, as in collectors' auto-resets
          where TorchRL keeps the old rows itself, they are filler).

    Examples:
        >>> import torch
        >>> from ltl_torchrl.envs import CraftEnv, Map
        >>> from ltl_torchrl.ltl import ACTIONS
        >>> env = CraftEnv(batch_size=[4], seed=0)
        >>> td = env.rollout(3)
        >>> td["next", "propositions"].shape
        torch.Size([4, 3, 12])
        >>> # replay a demonstration from a stored map: a short step loop
        >>> m = Map(agent=(3, 3), facing="down", objects={"apple": (1, 3), "flag": (5, 5)})
        >>> env = CraftEnv()
        >>> td = env.reset(maps=[m])
        >>> for a in ("up", "use"):
        ...     td["action"] = torch.tensor([ACTIONS.index(a)])
        ...     td = env.step(td)["next"]
        >>> td["inventory"], td["propositions"][0, 0].item()
        (tensor([[1., 0., 0.]]), True)
    """

    batch_locked = False
    _supports_set_state = True

    def __init__(
        self,
        *,
        batch_size: int | Sequence[int] = (),
        device: torch.device | str | None = None,
        horizon: int = W.HORIZON,
        place_prob: float = W.PLACE_PROB,
        one_hot_actions: bool = False,
        seed: int | None = None,
        memory: bool = False,
    ):
        if isinstance(batch_size, int):
            batch_size = (batch_size,)
        super().__init__(device=device, batch_size=torch.Size(batch_size))
        self.horizon = horizon
        self.place_prob = place_prob
        self.one_hot_actions = one_hot_actions
        self.memory = memory
        self._world_device = torch.device("cpu") if self.device is None else self.device
        self._make_specs()
        if seed is None:
            seed = int(torch.empty((), dtype=torch.int64).random_().item())
        self.set_seed(seed)

    # ----------------------------------------------------------------------------------------
    # specs and entries (ltl_torchrl.envs.tensordicts)

    def _make_specs(self) -> None:
        specs = craft_specs(self.batch_size, self.device, self.memory, self.one_hot_actions)
        self.full_observation_spec = specs.full_observation_spec
        self.state_spec = specs.state_spec
        self.action_spec = specs.action_spec
        self.reward_spec = specs.reward_spec
        self.full_done_spec = specs.full_done_spec

    def _memory_entries(self, world: W.World, td: TensorDictBase | None = None
                        ) -> dict[str, torch.Tensor]:
        """``seen``/``memory`` rows after ``world`` (seen so far: ``td["seen"]``, or nothing
        after a reset); none without ``memory``."""
        if not self.memory:
            return {}
        seen = None if td is None else flat_rows(td.get("seen"), td.batch_size.numel(),
                                                 td.batch_dims)
        seen = see(world.agent, seen)
        return {"seen": seen, "memory": recall(world.grid, world.agent, seen)}

    # ----------------------------------------------------------------------------------------
    # EnvBase API

    def _action_rows(self, td: TensorDictBase) -> torch.Tensor:
        """The ``int64 [n]`` action rows of ``td``, checked once here, where actions enter:
        an integer index in ``[0, 5)`` shaped ``[*B]`` (or ``[*B, 1]``), or with
        ``one_hot_actions`` an exact one-hot ``[*B, 5]`` (bool, integer or float 0/1).

        Raises:
            ValueError: no action, or one of another dtype, shape or value (a float index, an
                index out of range, a soft or all-zero one-hot), which would otherwise run as
                some other action.
        """
        return action_rows(td.get("action", None), td.batch_size, self.one_hot_actions,
                           f"{type(self).__name__}.step")

    def _step(self, tensordict: TensorDictBase) -> TensorDictBase:
        world, obs = W.step(world_from_tensordict(tensordict), self._action_rows(tensordict))
        truncated = world.steps >= self.horizon
        reward = torch.zeros(truncated.shape, device=truncated.device)
        done = step_entries(reward, torch.zeros_like(truncated), truncated)
        done.update(self._memory_entries(world, tensordict))
        return to_tensordict(world, obs, tensordict.batch_size, self.device, done)

    def _reset(
        self,
        tensordict: TensorDictBase | None = None,
        *,
        set_state: bool = False,
        maps: Sequence[Map] | None = None,
        required: torch.Tensor | None = None,
        **kwargs,
    ) -> TensorDictBase:
        batch, rows = self._reset_rows(tensordict, maps)
        world, obs = self._start_rows(tensordict, batch, rows, set_state, maps, required)
        out = merge_rows(tensordict, batch, rows, world, obs, self.device,
                         self._memory_entries(world))
        return set_not_done(out)

    def _set_seed(self, seed: int | None) -> None:
        self._generator = torch.Generator(device=self._world_device)
        if seed is None:
            self._generator.seed()
        else:
            self._generator.manual_seed(seed)

    # ----------------------------------------------------------------------------------------
    # reset helpers (shared with the task layer)

    def _reset_rows(
        self, tensordict: TensorDictBase | None, given: Sequence | None
    ) -> tuple[torch.Size, torch.Tensor | None]:
        """The output batch shape and the flat rows to reset (``None``: all of them).

        Without a tensordict, a ``()``-sized env takes its batch from ``given`` (the maps).
        """
        if tensordict is not None:
            batch = tensordict.batch_size
        elif self.batch_size or given is None:
            batch = self.batch_size
        else:
            batch = torch.Size([len(given)])
        reset = None if tensordict is None else tensordict.get("_reset", None)
        if reset is None:
            return batch, None
        reset = reset.reshape(batch.numel(), -1).any(-1)
        if reset.all():
            return batch, None
        return batch, reset.nonzero().squeeze(-1)

    def _start_rows(
        self,
        tensordict: TensorDictBase | None,
        batch: torch.Size,
        rows: torch.Tensor | None,
        set_state: bool,
        maps: Sequence[Map] | None,
        required: torch.Tensor | None,
    ) -> tuple[W.World, W.Observation]:
        """Step-0 worlds for the reset rows (all rows when ``rows`` is None)."""
        n = batch.numel()
        k = n if rows is None else rows.numel()
        device = self._world_device
        if maps is not None:
            if len(maps) == n and k != n:
                maps = [maps[i] for i in rows.tolist()]
            if len(maps) != k:
                raise ValueError(f"got {len(maps)} maps for {k} reset rows of a batch of {n}")
            return W.start(*maps_to_layout(maps, device))
        if set_state:
            state = world_from_tensordict(tensordict)
            layout = (state.grid, state.agent, state.facing, state.inventory)
            if rows is not None:
                layout = tuple(x.index_select(0, rows) for x in layout)
            return W.start(*layout)
        if required is not None:
            required = required.reshape(n, W.N_OBJECTS)
            if rows is not None:
                required = required.index_select(0, rows.to(required.device))
        return sample(k, self._generator, required, self.place_prob)

    # ----------------------------------------------------------------------------------------
    # conveniences

    @staticmethod
    def maps(tensordict: TensorDictBase) -> list[Map]:
        """The current layout of each row of ``tensordict`` as :class:`Map`\\ s (inventory is
        not part of a map)."""
        w = world_from_tensordict(tensordict)
        return layout_to_maps(w.grid, w.agent, w.facing)

    @staticmethod
    def required_mask(names_per_row: Sequence[Sequence[str]]) -> torch.Tensor:
        """Bool ``[n, 6]`` mask (``BASE_ATOMS`` order) for ``reset(required=...)``."""
        mask = torch.zeros(len(names_per_row), W.N_OBJECTS, dtype=torch.bool)
        for i, names in enumerate(names_per_row):
            for name in names:
                mask[i, BASE_ATOMS.index(name)] = True
        return mask
