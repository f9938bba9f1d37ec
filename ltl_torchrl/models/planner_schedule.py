"""The per-step plan of a batch of planner trees (``models.planner``): which nodes run at which
level, with which type's weights, and where their children and parents are."""

from __future__ import annotations

from collections.abc import Sequence
from typing import NamedTuple

import torch
from torch import Tensor


def cat_rows(xs: Sequence[Tensor]) -> Tensor:
    """``torch.cat`` that returns a lone tensor as it is."""
    return xs[0] if len(xs) == 1 else torch.cat(xs)


class PerType(NamedTuple):
    """The stacked per-type parameters of :class:`CompositionalPlanner`, split by type."""

    obs_weight: tuple[Tensor, ...]
    obs_bias: tuple[Tensor, ...]
    gru_w_obs: tuple[Tensor, ...]
    gru_w_parent: tuple[Tensor, ...]
    gru_w_child: tuple[Tensor, ...]
    gru_b_ih: tuple[Tensor, ...]
    gru_w_hh: tuple[Tensor, ...]
    gru_b_hh: tuple[Tensor, ...]
    combine_weight: tuple[Tensor, ...]
    combine_bias: tuple[Tensor, ...]
    out_weight: tuple[Tensor, ...]
    out_bias: tuple[Tensor, ...]


class Schedule:
    """Where every valid node of an ``[N, M]`` batch of trees goes in one planner step.

    Nodes are sorted by ``(height, type)``: ``idx [n]`` are their flat indices ``row * M + pos``,
    ``levels`` a list of ``(start, end, [(type, start, end), ...])`` slices of that order.
    ``child_pos [n, 2]`` / ``parent_flat [n]`` locate children (in the sorted order, ``n`` = none)
    and parents (flat, ``N * M`` = none); ``root_pos [N]`` is each row's root in sorted order and
    ``inv [N * M]`` each flat node's sorted position (``n`` for padding). The distinct
    (type, row) pairs, sorted by type into ``pair_groups``, have rows ``pair_row``;
    ``node_pair [n]`` is each node's pair.
    """

    def __init__(self, op: Tensor, children: Tensor, parent: Tensor, height: Tensor,
                 num_nodes: Tensor, num_types: int):
        n_rows, m = op.shape
        k = num_types
        flat_size = n_rows * m
        pad_key = m * k
        key = torch.where(op >= 0, height * k + op, pad_key).reshape(-1)
        perm = torch.sort(key, stable=True).indices
        counts = torch.bincount(key, minlength=pad_key + 1).tolist()  # host sync
        n = flat_size - counts[pad_key]
        levels: list[tuple[int, int, list[tuple[int, int, int]]]] = []
        start = 0
        for h in range(m):
            groups = []
            level_start = start
            for t in range(k):
                c = counts[h * k + t]
                if c:
                    groups.append((t, start, start + c))
                    start += c
            if groups:
                levels.append((level_start, start, groups))
            if start == n:
                break
        dev = op.device
        idx = perm[:n]
        row = torch.div(idx, m, rounding_mode="floor")
        inv = torch.empty_like(perm)
        inv[perm] = torch.arange(flat_size, device=dev)
        inv = inv.clamp_(max=n)  # padding nodes -> the zero row
        ch = children.reshape(-1, 2)[idx]
        ch_flat = (row * m).unsqueeze(1) + ch.clamp(min=0)
        par = parent.reshape(-1)[idx]
        op_s = op.reshape(-1)[idx]
        # distinct (type, row) pairs, type-major: the observation encoding is per pair
        pairs, self.node_pair = torch.unique(op_s * n_rows + row, return_inverse=True)
        pair_type = torch.div(pairs, n_rows, rounding_mode="floor")
        self.pair_row = pairs - pair_type * n_rows
        self.pair_groups = []
        start = 0
        for t, c in enumerate(torch.bincount(pair_type, minlength=k).tolist()):  # host sync
            if c:
                self.pair_groups.append((t, start, start + c))
                start += c
        self.group_sizes = [hi - lo for _, _, groups in levels for _, lo, hi in groups]
        self.n = n
        self.idx = idx
        self.inv = inv
        self.levels = levels
        self.child_pos = torch.where(ch >= 0, inv[ch_flat], n)
        self.parent_flat = torch.where(par >= 0, row * m + par, flat_size)
        self.root_pos = inv[torch.arange(n_rows, device=dev) * m + num_nodes - 1]
        self.shape = (n_rows, m)
