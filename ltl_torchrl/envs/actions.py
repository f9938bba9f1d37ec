"""Actions as they enter the Craft world: the one check of the actions a Craft env steps
(:func:`action_rows`, in ``CraftEnv._step``, hence ``CraftTaskEnv`` and the Gymnasium env too),
and action sequences given by name or index (:func:`action_ids`, :func:`pad_actions`).

An action that is not exactly one of ``ACTIONS`` raises ``ValueError`` instead of running as
another one (an index of 5 or 255 as ``use``, 4.9 truncated to 4, a soft or all-zero one-hot as
``down``). The check is vectorised: a few microseconds a batched step.
"""

from __future__ import annotations

import torch
from torch import Tensor

from ltl_torchrl.ltl.symbols import ACTIONS

#: Integer dtypes an action may have (torch's fully supported ones).
INTEGER_DTYPES = (torch.uint8, torch.int8, torch.int16, torch.int32, torch.int64)


def action_rows(action, batch: torch.Size, one_hot: bool, where: str) -> torch.Tensor:
    """``action`` as ``int64 [n]`` indices into ``ACTIONS`` (``n`` = ``batch.numel()``).

    Args:
        action: an integer tensor ``[*batch]`` (or ``[*batch, 1]``) of indices in ``[0, 5)``;
            with ``one_hot``, an exact one-hot ``[*batch, 5]`` (bool, integer or float 0/1).
        where: who asks, for the messages (e.g. ``"CraftEnv.step"``).

    Raises:
        ValueError: no action tensor, or one of another dtype, shape or value.
    """
    if not isinstance(action, torch.Tensor):
        raise ValueError(f"{where}: the input tensordict has no 'action' tensor")
    if one_hot:
        return _one_hot_rows(action, batch, where)
    return _index_rows(action, batch, where)


def _index_rows(action: torch.Tensor, batch: torch.Size, where: str) -> torch.Tensor:
    """``action`` (integer indices ``[*batch]`` or ``[*batch, 1]``) as ``int64 [n]`` rows."""
    if action.dtype not in INTEGER_DTYPES:
        raise ValueError(f"{where}: actions are integer indices into ACTIONS {ACTIONS}, "
                         f"got dtype {action.dtype}")
    if action.shape not in (batch, (*batch, 1)):
        raise ValueError(f"{where}: action of shape {list(action.shape)} for a batch of "
                         f"{list(batch)} (expected {list(batch)})")
    rows = action.reshape(batch.numel()).to(torch.int64)
    if rows.numel():
        lo, hi = torch.aminmax(rows)  # one reduction: the check costs a few microseconds
        if lo.item() < 0 or hi.item() >= len(ACTIONS):
            bad = rows[(rows < 0) | (rows >= len(ACTIONS))][0].item()
            raise ValueError(f"{where}: action {bad} is not an index into ACTIONS "
                             f"(0..{len(ACTIONS) - 1}: {', '.join(ACTIONS)})")
    return rows


def _one_hot_rows(action: torch.Tensor, batch: torch.Size, where: str) -> torch.Tensor:
    """``action`` (exact one-hots ``[*batch, 5]``: bool, integer or float) as ``int64 [n]``."""
    dtype = action.dtype
    if not (dtype == torch.bool or dtype in INTEGER_DTYPES or dtype.is_floating_point):
        raise ValueError(f"{where}: one-hot actions are bool, integer or float, got {dtype}")
    if action.shape != (*batch, len(ACTIONS)):
        raise ValueError(f"{where}: one-hot action of shape {list(action.shape)} for a batch "
                         f"of {list(batch)} (expected {[*batch, len(ACTIONS)]})")
    x = action.reshape(-1, len(ACTIONS))
    x = x.to(torch.uint8) if dtype == torch.bool else x
    rows = x.argmax(-1)
    exact = torch.nn.functional.one_hot(rows, len(ACTIONS)).to(x.dtype)
    if not torch.equal(x, exact):
        bad = ", ".join(f"{v:g}" for v in x[(x != exact).any(-1)][0].tolist())
        raise ValueError(f"{where}: action [{bad}] is not a one-hot over ACTIONS (one 1, the "
                         "rest 0)")
    return rows


def action_ids(actions) -> list[int]:
    """Indices into ``ACTIONS`` of a sequence of actions given by name or index (a tensor too).

    Raises:
        ValueError: an unknown name or an index out of range (the message names it).
    """
    if isinstance(actions, Tensor):
        actions = actions.tolist()
    out = []
    for a in actions:
        i = ACTIONS.index(a) if isinstance(a, str) and a in ACTIONS else a
        if isinstance(i, str) or not 0 <= int(i) < len(ACTIONS):
            raise ValueError(f"unknown action {a!r}: use one of {ACTIONS} or its index")
        out.append(int(i))
    return out


def pad_actions(sequences, length: int | None = None, device=None) -> Tensor:
    """``int64 [N, length]`` action indices of ``N`` sequences (names or indices), zero-padded
    (``length`` defaults to the longest sequence)."""
    ids = [action_ids(seq) for seq in sequences]
    out = torch.zeros(len(ids), max(map(len, ids), default=0) if length is None else length,
                      dtype=torch.int64)
    for i, seq in enumerate(ids):
        out[i, : len(seq)] = torch.tensor(seq, dtype=torch.int64)
    return out.to(device)
