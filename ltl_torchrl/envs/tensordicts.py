"""The TensorDict side of the Craft envs: the specs of their entries (:func:`craft_specs`) and
the conversions between tensordicts and flat rows of :class:`~.world.World` /
:class:`~.world.Observation`, which ``CraftEnv`` and ``CraftTaskEnv`` share.

The rules of :mod:`.world` run on flat rows ``[n, ...]``; a tensordict of batch shape ``B`` holds
``n = B.numel()`` of them (:func:`flat_rows` and :func:`unrows` convert).
"""

from __future__ import annotations

from typing import NamedTuple

import torch
from tensordict import TensorDict, TensorDictBase
from torchrl.data.tensor_specs import (
    Binary,
    Bounded,
    Categorical,
    Composite,
    OneHot,
    TensorSpec,
    Unbounded,
)

from ltl_torchrl.envs import world as W
from ltl_torchrl.ltl.symbols import ACTIONS, FACINGS

# ("grid", "agent", "facing", "inventory", "distance", "closer", "steps")
WORLD_KEYS = W.World._fields
OBSERVATION_KEYS = W.Observation._fields  # ("window", "inventory", "facing", "propositions")


class CraftSpecs(NamedTuple):
    """The specs of a Craft env (:func:`craft_specs`), by the ``EnvBase`` attribute they set."""

    full_observation_spec: Composite
    state_spec: Composite
    action_spec: TensorSpec
    reward_spec: TensorSpec
    full_done_spec: Composite


def world_spec(batch: torch.Size, device) -> Composite:
    """The spec of the ``"world"`` entries (the whole state of a Craft env)."""
    B, d, i64 = batch, device, torch.int64
    return Composite(
        grid=Bounded(0, W.N_OBJECTS, shape=(*B, W.SIZE, W.SIZE), dtype=i64, device=d),
        agent=Bounded(0, W.SIZE - 1, shape=(*B, 2), dtype=i64, device=d),
        facing=Bounded(0, len(FACINGS) - 1, shape=B, dtype=i64, device=d),
        inventory=Unbounded(shape=(*B, W.N_ITEMS), dtype=i64, device=d),
        distance=Bounded(0, W.ABSENT_DISTANCE, shape=(*B, W.N_OBJECTS), dtype=i64, device=d),
        closer=Binary(n=W.N_OBJECTS, shape=(*B, W.N_OBJECTS), dtype=torch.bool, device=d),
        steps=Unbounded(shape=B, dtype=i64, device=d),
        shape=B,
        device=d,
    )


def craft_specs(batch: torch.Size, device, memory: bool, one_hot_actions: bool) -> CraftSpecs:
    """The specs of ``CraftEnv(batch_size=batch, memory=..., one_hot_actions=...)`` (the keys
    of its class docstring)."""
    B, d = batch, device
    view = (W.N_CHANNELS, W.VIEW, W.VIEW)
    observation = Composite(
        window=Bounded(0.0, 1.0, shape=(*B, *view), dtype=torch.float32, device=d),
        inventory=Unbounded(shape=(*B, W.N_ITEMS), dtype=torch.float32, device=d),
        facing=Bounded(0.0, 1.0, shape=(*B, len(FACINGS)), dtype=torch.float32, device=d),
        propositions=Binary(
            n=W.N_PROPOSITIONS, shape=(*B, W.N_PROPOSITIONS), dtype=torch.bool, device=d
        ),
        world=world_spec(B, d),
        shape=B,
        device=d,
    )
    state = Composite(world=world_spec(B, d), shape=B, device=d)
    if memory:
        mem = (W.N_CHANNELS, W.MEMORY, W.MEMORY)
        observation["memory"] = Bounded(0.0, 1.0, shape=(*B, *mem), dtype=torch.float32, device=d)
        seen = Binary(shape=(*B, W.FRAME, W.FRAME), dtype=torch.bool, device=d)
        observation["seen"] = seen
        state["seen"] = seen.clone()
    if one_hot_actions:
        action = OneHot(len(ACTIONS), shape=(*B, len(ACTIONS)), device=d)
    else:
        action = Categorical(len(ACTIONS), shape=B, dtype=torch.int64, device=d)
    reward = Unbounded(shape=(*B, 1), dtype=torch.float32, device=d)
    done = Categorical(2, shape=(*B, 1), dtype=torch.bool, device=d)
    done = Composite(done=done, terminated=done.clone(), truncated=done.clone(), shape=B, device=d)
    return CraftSpecs(observation, state, action, reward, done)


def world_from_tensordict(td: TensorDictBase) -> W.World:
    """The :class:`~ltl_torchrl.envs.world.World` of ``td["world"]``, rows flattened."""
    node = td.get("world")
    n = td.batch_size.numel()
    return W.World(*(flat_rows(node.get(k), n, td.batch_dims) for k in WORLD_KEYS))


def to_tensordict(
    world: W.World,
    obs: W.Observation,
    batch: torch.Size,
    device,
    extra: dict[str, torch.Tensor] | None = None,
) -> TensorDict:
    """Observation, world and ``extra`` entries from flat rows (``batch``: output shape)."""
    nb = len(batch)
    out = {k: unrows(v, batch, nb) for k, v in zip(OBSERVATION_KEYS, obs, strict=True)}
    if extra:
        out.update({k: unrows(v, batch, nb) for k, v in extra.items()})
    # `_new_unsafe` skips TensorDict's per-entry validation: shapes hold by construction
    out["world"] = TensorDict._new_unsafe(
        {k: unrows(v, batch, nb) for k, v in zip(WORLD_KEYS, world, strict=True)},
        batch_size=batch,
        device=device,
    )
    return TensorDict._new_unsafe(out, batch_size=batch, device=device)


def step_entries(reward, terminated, truncated) -> dict[str, torch.Tensor]:
    """Reward and done flags as ``[n, 1]`` rows from ``[n]`` tensors."""
    return {
        "reward": reward[:, None],
        "terminated": terminated[:, None],
        "truncated": truncated[:, None],
        "done": (terminated | truncated)[:, None],
    }


def set_not_done(td: TensorDict) -> TensorDict:
    """Reset outputs: every done flag False."""
    for key in ("terminated", "truncated", "done"):
        td.set(key, torch.zeros((*td.batch_size, 1), dtype=torch.bool, device=td.device))
    return td


def merge_rows(
    tensordict: TensorDictBase | None,
    batch: torch.Size,
    rows: torch.Tensor | None,
    world: W.World,
    obs: W.Observation,
    device,
    extra: dict[str, torch.Tensor] | None = None,
) -> TensorDict:
    """Full-batch reset output: reset ``rows`` from ``world``/``obs``/``extra`` (flat rows of
    the reset rows only), the other rows as in the input ``tensordict``."""
    extra = extra or {}
    if rows is None:
        return to_tensordict(world, obs, batch, device, extra)
    n = batch.numel()
    if tensordict is None or "world" not in tensordict.keys():
        # auto-reset (the input holds only "_reset"): TorchRL keeps the other rows itself,
        # so they may hold anything; here, copies of a reset row (one gather per entry)
        order = torch.arange(len(rows), device=rows.device)
        spread = rows.new_zeros(n).index_copy_(0, rows, order)

        def take(x: torch.Tensor) -> torch.Tensor:
            return x.index_select(0, spread)

        world, obs = W.World(*map(take, world)), W.Observation(*map(take, obs))
        return to_tensordict(world, obs, batch, device, {k: take(x) for k, x in extra.items()})
    base = world_from_tensordict(tensordict)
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
    return to_tensordict(world, obs, batch, device, extra)


def flat_rows(x: torch.Tensor, n: int, batch_dims: int) -> torch.Tensor:
    """Flatten the batch dims of ``x`` into one leading dim of size ``n``."""
    if batch_dims == 1:
        return x
    return x.reshape((n, *x.shape[batch_dims:]))


def unrows(x: torch.Tensor, batch: torch.Size, batch_dims: int) -> torch.Tensor:
    """The inverse of :func:`flat_rows`: ``x [n, ...]`` as ``[*batch, ...]``."""
    if batch_dims == 1:
        return x
    return x.reshape((*batch, *x.shape[1:]))
