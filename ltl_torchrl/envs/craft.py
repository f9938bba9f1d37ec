"""``CraftEnv``: the batched, stateless TorchRL env of the Craft world (docs/spec.md §2)."""

from __future__ import annotations

from collections.abc import Sequence

import torch
from tensordict import TensorDict, TensorDictBase
from torchrl.data.tensor_specs import Binary, Bounded, Categorical, Composite, OneHot, Unbounded
from torchrl.envs.common import EnvBase

from ltl_torchrl.envs import world as W
from ltl_torchrl.envs.actions import action_rows
from ltl_torchrl.envs.maps import Map, layout_to_maps, maps_to_layout
from ltl_torchrl.ltl.symbols import ACTIONS, BASE_ATOMS

# ("grid", "agent", "facing", "inventory", "distance", "closer", "steps")
WORLD_KEYS = W.World._fields
OBSERVATION_KEYS = W.Observation._fields  # ("window", "inventory", "facing", "propositions")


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
            centred on the robot (:func:`~ltl_torchrl.envs.world.recall`), and carry the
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
    # specs

    def _world_spec(self) -> Composite:
        B, d, i64 = self.batch_size, self.device, torch.int64
        return Composite(
            grid=Bounded(0, W.N_OBJECTS, shape=(*B, W.SIZE, W.SIZE), dtype=i64, device=d),
            agent=Bounded(0, W.SIZE - 1, shape=(*B, 2), dtype=i64, device=d),
            facing=Bounded(0, len(W.FACINGS) - 1, shape=B, dtype=i64, device=d),
            inventory=Unbounded(shape=(*B, W.N_ITEMS), dtype=i64, device=d),
            distance=Bounded(0, W.ABSENT_DISTANCE, shape=(*B, W.N_OBJECTS), dtype=i64, device=d),
            closer=Binary(n=W.N_OBJECTS, shape=(*B, W.N_OBJECTS), dtype=torch.bool, device=d),
            steps=Unbounded(shape=B, dtype=i64, device=d),
            shape=B,
            device=d,
        )

    def _make_specs(self) -> None:
        B, d = self.batch_size, self.device
        view = (W.N_CHANNELS, W.VIEW, W.VIEW)
        self.full_observation_spec = Composite(
            window=Bounded(0.0, 1.0, shape=(*B, *view), dtype=torch.float32, device=d),
            inventory=Unbounded(shape=(*B, W.N_ITEMS), dtype=torch.float32, device=d),
            facing=Bounded(0.0, 1.0, shape=(*B, len(W.FACINGS)), dtype=torch.float32, device=d),
            propositions=Binary(
                n=W.N_PROPOSITIONS, shape=(*B, W.N_PROPOSITIONS), dtype=torch.bool, device=d
            ),
            world=self._world_spec(),
            shape=B,
            device=d,
        )
        self.state_spec = Composite(world=self._world_spec(), shape=B, device=d)
        if self.memory:
            mem = (W.N_CHANNELS, W.MEMORY, W.MEMORY)
            self.full_observation_spec["memory"] = Bounded(
                0.0, 1.0, shape=(*B, *mem), dtype=torch.float32, device=d
            )
            seen = Binary(shape=(*B, W.FRAME, W.FRAME), dtype=torch.bool, device=d)
            self.full_observation_spec["seen"] = seen
            self.state_spec["seen"] = seen.clone()
        if self.one_hot_actions:
            self.action_spec = OneHot(len(ACTIONS), shape=(*B, len(ACTIONS)), device=d)
        else:
            self.action_spec = Categorical(len(ACTIONS), shape=B, dtype=torch.int64, device=d)
        self.reward_spec = Unbounded(shape=(*B, 1), dtype=torch.float32, device=d)
        done = Categorical(2, shape=(*B, 1), dtype=torch.bool, device=d)
        self.full_done_spec = Composite(
            done=done, terminated=done.clone(), truncated=done.clone(), shape=B, device=d
        )

    # ----------------------------------------------------------------------------------------
    # TensorDict <-> World

    @staticmethod
    def world_from_tensordict(td: TensorDictBase) -> W.World:
        """The :class:`~ltl_torchrl.envs.world.World` of ``td["world"]``, rows flattened."""
        node = td.get("world")
        n = td.batch_size.numel()
        return W.World(*(flat_rows(node.get(k), n, td.batch_dims) for k in WORLD_KEYS))

    def _to_tensordict(
        self,
        world: W.World,
        obs: W.Observation,
        batch: torch.Size,
        extra: dict[str, torch.Tensor] | None = None,
    ) -> TensorDict:
        """Observation, world and ``extra`` entries from flat rows (``batch``: output shape)."""
        nb = len(batch)
        out = {k: _unrows(v, batch, nb) for k, v in zip(OBSERVATION_KEYS, obs, strict=True)}
        if extra:
            out.update({k: _unrows(v, batch, nb) for k, v in extra.items()})
        # `_new_unsafe` skips TensorDict's per-entry validation: shapes hold by construction
        out["world"] = TensorDict._new_unsafe(
            {k: _unrows(v, batch, nb) for k, v in zip(WORLD_KEYS, world, strict=True)},
            batch_size=batch,
            device=self.device,
        )
        return TensorDict._new_unsafe(out, batch_size=batch, device=self.device)

    @staticmethod
    def _step_entries(reward, terminated, truncated) -> dict[str, torch.Tensor]:
        """Reward and done flags as ``[n, 1]`` rows from ``[n]`` tensors."""
        return {
            "reward": reward[:, None],
            "terminated": terminated[:, None],
            "truncated": truncated[:, None],
            "done": (terminated | truncated)[:, None],
        }

    def _memory_entries(self, world: W.World, td: TensorDictBase | None = None
                        ) -> dict[str, torch.Tensor]:
        """``seen``/``memory`` rows after ``world`` (seen so far: ``td["seen"]``, or nothing
        after a reset); none without ``memory``."""
        if not self.memory:
            return {}
        seen = None if td is None else flat_rows(td.get("seen"), td.batch_size.numel(),
                                                 td.batch_dims)
        seen = W.see(world.agent, seen)
        return {"seen": seen, "memory": W.recall(world.grid, world.agent, seen)}

    @staticmethod
    def _set_not_done(td: TensorDict) -> TensorDict:
        """Reset outputs: every done flag False."""
        for key in ("terminated", "truncated", "done"):
            td.set(key, torch.zeros((*td.batch_size, 1), dtype=torch.bool, device=td.device))
        return td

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
        world, obs = W.step(self.world_from_tensordict(tensordict), self._action_rows(tensordict))
        truncated = world.steps >= self.horizon
        reward = torch.zeros(truncated.shape, device=truncated.device)
        done = self._step_entries(reward, torch.zeros_like(truncated), truncated)
        done.update(self._memory_entries(world, tensordict))
        return self._to_tensordict(world, obs, tensordict.batch_size, done)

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
        out = self._merge_rows(tensordict, batch, rows, world, obs, self._memory_entries(world))
        return self._set_not_done(out)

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
            state = self.world_from_tensordict(tensordict)
            layout = (state.grid, state.agent, state.facing, state.inventory)
            if rows is not None:
                layout = tuple(x.index_select(0, rows) for x in layout)
            return W.start(*layout)
        if required is not None:
            required = required.reshape(n, W.N_OBJECTS)
            if rows is not None:
                required = required.index_select(0, rows.to(required.device))
        return W.sample(k, self._generator, required, self.place_prob)

    def _merge_rows(
        self,
        tensordict: TensorDictBase | None,
        batch: torch.Size,
        rows: torch.Tensor | None,
        world: W.World,
        obs: W.Observation,
        extra: dict[str, torch.Tensor] | None = None,
    ) -> TensorDict:
        """Full-batch reset output: reset ``rows`` from ``world``/``obs``/``extra`` (flat
        rows of the reset rows only), the other rows as in the input ``tensordict``."""
        extra = extra or {}
        if rows is None:
            return self._to_tensordict(world, obs, batch, extra)
        n = batch.numel()
        if tensordict is None or "world" not in tensordict.keys():
            # auto-reset (the input holds only "_reset"): TorchRL keeps the other rows itself,
            # so they may hold anything; here, copies of a reset row (one gather per entry)
            order = torch.arange(len(rows), device=rows.device)
            spread = rows.new_zeros(n).index_copy_(0, rows, order)

            def take(x: torch.Tensor) -> torch.Tensor:
                return x.index_select(0, spread)

            world, obs = W.World(*map(take, world)), W.Observation(*map(take, obs))
            return self._to_tensordict(world, obs, batch, {k: take(x) for k, x in extra.items()})
        base = self.world_from_tensordict(tensordict)
        base_obs = W.observe(base)
        base_extra = {}
        for key, x in extra.items():
            old = tensordict.get(key, None)
            base_extra[key] = (
                x.new_zeros(n, *x.shape[1:]) if old is None else flat_rows(old, n, len(batch))
            )

        def merge(b: torch.Tensor, x: torch.Tensor) -> torch.Tensor:
            return b.index_copy(0, rows, x)

        world = W.World(*map(merge, base, world))
        obs = W.Observation(*map(merge, base_obs, obs))
        extra = {k: merge(base_extra[k], x) for k, x in extra.items()}
        return self._to_tensordict(world, obs, batch, extra)

    # ----------------------------------------------------------------------------------------
    # conveniences

    @classmethod
    def maps(cls, tensordict: TensorDictBase) -> list[Map]:
        """The current layout of each row of ``tensordict`` as :class:`Map`\\ s (inventory is
        not part of a map)."""
        w = cls.world_from_tensordict(tensordict)
        return layout_to_maps(w.grid, w.agent, w.facing)

    @staticmethod
    def required_mask(names_per_row: Sequence[Sequence[str]]) -> torch.Tensor:
        """Bool ``[n, 6]`` mask (``BASE_ATOMS`` order) for ``reset(required=...)``."""
        mask = torch.zeros(len(names_per_row), W.N_OBJECTS, dtype=torch.bool)
        for i, names in enumerate(names_per_row):
            for name in names:
                mask[i, BASE_ATOMS.index(name)] = True
        return mask


def flat_rows(x: torch.Tensor, n: int, batch_dims: int) -> torch.Tensor:
    """Flatten the batch dims of ``x`` into one leading dim of size ``n``."""
    if batch_dims == 1:
        return x
    return x.reshape((n, *x.shape[batch_dims:]))


def _unrows(x: torch.Tensor, batch: torch.Size, batch_dims: int) -> torch.Tensor:
    if batch_dims == 1:
        return x
    return x.reshape((*batch, *x.shape[1:]))
