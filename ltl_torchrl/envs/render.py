"""Pictures of a Craft world for people: an RGB array and a one-character-per-cell text.

Both take a :class:`~ltl_torchrl.envs.Map`, a :class:`~ltl_torchrl.envs.world.World`, or a
TensorDict with a ``"world"`` entry (``index`` picks the row of a batch).
:func:`render_execution` replays actions from a map and renders every step: a video for the
experiment dashboards and ``python -m ltl_torchrl.parse --execute``; :func:`save_gif` writes
one with Pillow.

Examples:
    >>> from ltl_torchrl.envs import Map
    >>> from ltl_torchrl.envs.render import render_rgb, render_text
    >>> m = Map(agent=(3, 3), facing="up", objects={"apple": (1, 3), "tree": (5, 5)})
    >>> render_text(m).splitlines()
    ['.......', '...a...', '.......', '...^...', '.......', '.....T.', '.......']
    >>> render_rgb(m).shape
    (240, 224, 3)
    >>> render_execution(m, ["up", "use"]).shape    # start + 2 steps, TorchRL's [T, C, H, W]
    torch.Size([3, 3, 180, 168])
    >>> import io
    >>> gif = io.BytesIO()
    >>> save_gif(render_execution(m, ["up", "use"], legend=True), gif)
    >>> gif.getvalue()[:6]
    b'GIF89a'
"""

from __future__ import annotations

import os
import textwrap
from collections.abc import Sequence
from typing import BinaryIO

import numpy as np
import torch

from ltl_torchrl.envs import world as W
from ltl_torchrl.envs.actions import action_ids
from ltl_torchrl.envs.maps import Map, maps_to_layout
from ltl_torchrl.ltl.symbols import ACTIONS, BASE_ATOMS, FACINGS, ITEMS

CHARS = {"apple": "a", "orange": "o", "pear": "p", "flag": "F", "house": "H", "tree": "T"}
AGENT_CHARS = {"down": "v", "up": "^", "left": "<", "right": ">"}
EMPTY_CHAR = "."

COLOURS = {  # RGB
    "apple": (214, 39, 40),
    "orange": (255, 150, 30),
    "pear": (170, 200, 40),
    "flag": (50, 90, 220),
    "house": (140, 86, 50),
    "tree": (30, 120, 50),
}
BACKGROUND = (242, 242, 242)
GRID_LINE = (200, 200, 200)
TEXT = (20, 20, 20)
AGENT = (40, 40, 40)
AGENT_MARK = (255, 255, 255)


def _layout(state, index: int = 0) -> tuple[np.ndarray, tuple[int, int], int, list[int]]:
    """``(grid [7,7] ids, (row, col), facing index, inventory counts)`` of one world."""
    if isinstance(state, Map):
        grid = np.zeros((W.SIZE, W.SIZE), dtype=np.int64)
        for name, (r, c) in state.objects.items():
            grid[r, c] = 1 + BASE_ATOMS.index(name)
        return grid, state.agent, FACINGS.index(state.facing), [0] * len(ITEMS)
    if not isinstance(state, W.World):  # a TensorDict with a "world" entry
        node = state.get("world")
        state = W.World(*(node.get(k).reshape(-1, *node.get(k).shape[node.batch_dims :])
                          for k in W.World._fields))
    grid = state.grid[index].cpu().numpy()
    r, c = (int(x) for x in state.agent[index])
    return grid, (r, c), int(state.facing[index]), [int(x) for x in state.inventory[index]]


def render_text(state, index: int = 0, inventory: bool = True) -> str:
    """One character per cell (``a o p F H T`` objects, ``v ^ < >`` the robot, ``.`` empty);
    with ``inventory``, a last line ``held: ...`` when something is held."""
    grid, (ar, ac), facing, held = _layout(state, index)
    rows = []
    for r in range(W.SIZE):
        row = []
        for c in range(W.SIZE):
            if (r, c) == (ar, ac):
                row.append(AGENT_CHARS[FACINGS[facing]])
            elif grid[r, c]:
                row.append(CHARS[BASE_ATOMS[grid[r, c] - 1]])
            else:
                row.append(EMPTY_CHAR)
        rows.append("".join(row))
    if inventory and any(held):
        rows.append("held: " + " ".join(f"{ITEMS[i]}x{k}" for i, k in enumerate(held) if k))
    return "\n".join(rows)


def _triangle(size: int, facing: str) -> np.ndarray:
    """Bool ``[size, size]`` mask of a triangle pointing towards ``facing``."""
    y, x = (np.mgrid[0:size, 0:size] + 0.5) / size
    down = (y >= 0.2) & (y <= 0.8) & (np.abs(x - 0.5) <= 0.3 * (0.8 - y) / 0.6)
    return {"down": down, "up": down[::-1], "right": down.T, "left": down.T[:, ::-1]}[facing]


def render_rgb(state, index: int = 0, cell: int = 32) -> np.ndarray:
    """``uint8 [H, W, 3]`` picture: the 7x7 grid (``cell`` pixels a side), landmarks as
    filled cells, items as smaller squares, the robot as a dark square with a white triangle
    pointing where it faces; under the grid, a strip with the held items."""
    grid, (ar, ac), facing, held = _layout(state, index)
    strip = cell // 2
    img = np.empty((W.SIZE * cell + strip, W.SIZE * cell, 3), dtype=np.uint8)
    img[:] = BACKGROUND
    img[: W.SIZE * cell : cell, :] = GRID_LINE
    img[: W.SIZE * cell, ::cell] = GRID_LINE
    img[: W.SIZE * cell, -1] = GRID_LINE
    img[W.SIZE * cell, :] = GRID_LINE

    def box(r: int, c: int, margin: int) -> tuple[slice, slice]:
        return (slice(r * cell + margin, (r + 1) * cell - margin + 1),
                slice(c * cell + margin, (c + 1) * cell - margin + 1))

    for r in range(W.SIZE):
        for c in range(W.SIZE):
            if grid[r, c]:
                name = BASE_ATOMS[grid[r, c] - 1]
                margin = cell // 4 if name in ITEMS else 2
                img[box(r, c, margin)] = COLOURS[name]
    img[box(ar, ac, 3)] = AGENT
    inner = box(ar, ac, 3)
    side = inner[0].stop - inner[0].start
    patch = img[inner]
    patch[_triangle(side, FACINGS[facing])] = AGENT_MARK
    x = 2
    for i, count in enumerate(held):
        for _ in range(count):
            top = W.SIZE * cell
            img[top + 2 : top + strip - 1, x : x + strip - 3] = COLOURS[ITEMS[i]]
            x += strip
    return img


def _with_caption(frame: np.ndarray, lines: list[str]) -> np.ndarray:
    """``frame`` under a white band holding ``lines`` of text."""
    from PIL import Image, ImageDraw

    line_h = 12
    band = Image.new("RGB", (frame.shape[1], line_h * len(lines) + 4), (255, 255, 255))
    draw = ImageDraw.Draw(band)
    for k, line in enumerate(lines):
        draw.text((3, 2 + k * line_h), line, fill=TEXT)
    return np.concatenate([np.asarray(band), frame])


def _with_legend(frame: np.ndarray, names: Sequence[str]) -> np.ndarray:
    """``frame`` over a white band naming the colour of each object in ``names``."""
    from PIL import Image, ImageDraw

    line_h, width = 14, frame.shape[1]
    draw = ImageDraw.Draw(Image.new("RGB", (1, 1)))
    entries = [(name, 14 + int(draw.textlength(name)) + 8) for name in names]
    rows: list[list[tuple[str, int]]] = [[]]
    for entry in entries:  # wrap the entries to the frame's width
        if rows[-1] and sum(w for _, w in rows[-1]) + entry[1] > width - 3:
            rows.append([])
        rows[-1].append(entry)
    band = Image.new("RGB", (width, line_h * len(rows) + 4), (255, 255, 255))
    draw = ImageDraw.Draw(band)
    for k, row in enumerate(rows):
        x, y = 3, 3 + k * line_h
        for name, w in row:
            draw.rectangle((x, y + 1, x + 9, y + 10), fill=COLOURS[name])
            draw.text((x + 14, y), name, fill=TEXT)
            x += w
    return np.concatenate([frame, np.asarray(band)])


def render_execution(map_: Map, actions: Sequence[int | str], cell: int = 24,
                     caption: str | None = None, legend: bool = False) -> torch.Tensor:
    """``uint8 [len(actions) + 1, 3, H, W]`` frames (TorchRL's video layout) of the robot
    executing ``actions`` (names or indices of ``ACTIONS``) from ``map_``: the start, then
    the world after each action, stepped by :mod:`~ltl_torchrl.envs.world`'s rules.

    With ``caption`` (e.g. the formula), every frame gets a band on top with the caption
    wrapped to the frame's width and the step's action; with ``legend``, a band under the
    grid naming the colour of each object on the map.
    """
    if not isinstance(map_, Map):
        raise TypeError(f"render_execution replays from a Map, got {type(map_).__name__}")
    ids = action_ids(actions)
    world, _ = W.start(*maps_to_layout([map_]))
    frames = [render_rgb(world, cell=cell)]
    for a in ids:
        world, _ = W.step(world, torch.tensor([a]))
        frames.append(render_rgb(world, cell=cell))
    if caption is not None:
        text = textwrap.wrap(caption, max(frames[0].shape[1] // 6, 8))
        labels = ["start"] + [f"step {t + 1}/{len(ids)}: {ACTIONS[a]}" for t, a in enumerate(ids)]
        frames = [_with_caption(f, text + [label]) for f, label in zip(frames, labels, strict=True)]
    if legend and map_.objects:
        frames = [_with_legend(f, list(map_.objects)) for f in frames]
    return torch.from_numpy(np.stack(frames)).permute(0, 3, 1, 2).contiguous()


def save_gif(frames: torch.Tensor | Sequence[np.ndarray], file: str | os.PathLike | BinaryIO,
             fps: float = 2.0) -> None:
    """Write ``frames`` (``uint8 [T, 3, H, W]`` as :func:`render_execution` gives them, or
    ``[H, W, 3]`` RGB arrays) to ``file`` (a path or a binary file) as a looping GIF.

    Pillow encodes it under one palette for all frames: exact when they hold at most 256
    colours together (rendered worlds do), else Pillow's median cut of the first frame.
    """
    from PIL import Image

    if isinstance(frames, torch.Tensor):
        rgb = frames.permute(0, 2, 3, 1).cpu().numpy()
    else:
        rgb = np.stack([np.asarray(f) for f in frames])
    if rgb.ndim != 4 or rgb.shape[-1] != 3 or rgb.dtype != np.uint8 or not len(rgb):
        raise ValueError(f"frames must be uint8 RGB pictures, got {rgb.dtype} {list(rgb.shape)}")
    codes = (rgb[..., 0].astype(np.int32) << 16) | (rgb[..., 1].astype(np.int32) << 8) | rgb[..., 2]
    colours, index = np.unique(codes, return_inverse=True)
    if len(colours) <= 256:
        palette = np.stack([colours >> 16, (colours >> 8) & 255, colours & 255], -1)
        images = []
        for idx in index.reshape(codes.shape).astype(np.uint8):
            image = Image.fromarray(idx)  # "L", made "P" by its palette
            image.putpalette(palette.astype(np.uint8).ravel().tolist())
            images.append(image)
    else:
        first = Image.fromarray(rgb[0]).quantize(256)
        images = [Image.fromarray(f).quantize(palette=first) for f in rgb]
    images[0].save(file, format="GIF", save_all=True, append_images=images[1:], loop=0,
                   duration=round(1000 / fps))
