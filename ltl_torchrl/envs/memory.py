"""The robot's memory of the map (``CraftEnv(memory=True)``, docs/planner.md): which cells any
window has shown since the reset (:func:`see`) and their contents centred on the robot
(:func:`recall`), batched like the rules of :mod:`.world`.

Seen cells live in the *padded frame*, the ``FRAME x FRAME`` (11 x 11) square of the map and the
2-cell off-map ring a window can show; the memory is the ``MEMORY x MEMORY`` (13 x 13) square
around the robot, which covers the whole map from any cell.
"""

from __future__ import annotations

from typing import NamedTuple

import torch
from torch import Tensor

from ltl_torchrl.envs import world as W


class _FrameTables(NamedTuple):
    """Index tables of the padded frame (:func:`_frame_tables`)."""

    window: Tensor  # [CELLS, 25] padded-frame index of each window cell around a cell
    cells: Tensor  # [FRAME * FRAME] flat cell of each padded-frame cell, CELLS off-map
    memory: Tensor  # [CELLS, MEMORY ** 2] padded-frame index of each memory cell around a cell,
    #                 FRAME * FRAME outside the frame


_FRAME_TABLES: dict[torch.device, _FrameTables] = {}


def _frame_tables(device: torch.device) -> _FrameTables:
    """The :class:`_FrameTables` on ``device`` (built once per device, then cached)."""
    cached = _FRAME_TABLES.get(device)
    if cached is None:
        size, pad, frame = W.SIZE, W.PAD, W.FRAME
        rows = torch.arange(size).repeat_interleave(size)  # [CELLS]
        cols = torch.arange(size).repeat(size)
        offsets = W.window_offsets()  # [25, 2]
        reach = range(-(size - 1), size)
        ego = torch.tensor([(dr, dc) for dr in reach for dc in reach])  # [MEMORY ** 2, 2]
        frame_r = torch.arange(frame).repeat_interleave(frame) - pad  # map row of frame cells
        frame_c = torch.arange(frame).repeat(frame) - pad

        def framed(r: Tensor, c: Tensor) -> Tensor:
            inside = (r >= -pad) & (r < size + pad) & (c >= -pad) & (c < size + pad)
            return torch.where(inside, (r + pad) * frame + c + pad, frame * frame)

        cached = _FrameTables(
            window=framed(rows[:, None] + offsets[:, 0], cols[:, None] + offsets[:, 1]),
            cells=W.flat_index(frame_r, frame_c),
            memory=framed(rows[:, None] + ego[:, 0], cols[:, None] + ego[:, 1]),
        )
        cached = _FrameTables(*(t.to(device) for t in cached))
        _FRAME_TABLES[device] = cached
    return cached


def see(agent: Tensor, seen: Tensor | None = None) -> Tensor:
    """Bool ``[n, FRAME, FRAME]``: the padded-frame cells shown so far (``seen``, ``None`` at the
    start) plus the window of a robot at ``agent [n, 2]``."""
    n = len(agent)
    frame = W.FRAME
    if seen is None:
        seen = torch.zeros(n, frame, frame, dtype=torch.bool, device=agent.device)
    shown = _frame_tables(agent.device).window.index_select(0, W.flat_cell(agent))
    return seen.reshape(n, frame * frame).scatter(1, shown, True).view(n, frame, frame)


def recall(grid: Tensor, agent: Tensor, seen: Tensor) -> Tensor:
    """Float ``[n, 8, MEMORY, MEMORY]``: the robot's memory of the map, centred on it.

    Every cell shown so far (:func:`see`) gets the window's one-hot channel of its content, cells
    never seen are all zeros. The content is the current one: the grid only changes in the
    faced cell, which is always in view, so this is also the content last seen.
    """
    n = len(agent)
    t = _frame_tables(agent.device)
    channels, side = W.N_CHANNELS, W.MEMORY
    unknown = channels  # an extra channel, dropped: unseen or outside the frame
    frame = W.with_off_map(grid).gather(1, t.cells.expand(n, -1))  # [n, FRAME ** 2]
    frame = frame.masked_fill(~seen.reshape(n, W.FRAME * W.FRAME), unknown)
    frame = torch.cat([frame, frame.new_full((n, 1), unknown)], 1)
    ids = frame.gather(1, t.memory.index_select(0, W.flat_cell(agent)))  # [n, MEMORY ** 2]
    memory = torch.zeros(n, channels + 1, side * side, device=agent.device)
    memory.scatter_(1, ids[:, None, :], W.tables(agent.device).one.expand(n, 1, side * side))
    return memory[:, :channels].view(n, channels, side, side)
