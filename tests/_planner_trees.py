"""Test helpers: random planner trees and an unbatched reference planner step."""

from __future__ import annotations

import random

import torch
import torch.nn.functional as F

from ltl_torchrl.envs.formula_tensors import NODE_VOCAB
from ltl_torchrl.ltl.formula import Formula
from ltl_torchrl.ltl.symbols import BASE_ATOMS, BINARY, PROPOSITIONS, UNARY


def random_formula(rng: random.Random, depth: int) -> Formula:
    """A random tree over every planner node type (atoms incl. closer_*, all operators)."""
    if depth == 0 or rng.random() < 0.25:
        return Formula(rng.choice(PROPOSITIONS))
    if rng.random() < 0.5:
        return Formula(rng.choice(UNARY), (random_formula(rng, depth - 1),))
    return Formula(rng.choice(BINARY), (random_formula(rng, depth - 1),
                                        random_formula(rng, depth - 1)))


def grounded(f: Formula) -> Formula:
    """Replace base atoms p by (closer_p U p), as ltl's ``ground`` does (kept local for tests)."""
    if f.op in BASE_ATOMS:
        return Formula("U", (Formula(f"closer_{f.op}"), f))
    return Formula(f.op, tuple(grounded(c) for c in f.children))


def random_obs(gen: torch.Generator, n: int, memory: bool = False) -> dict[str, torch.Tensor]:
    """Observation entries of the shapes in docs/design.md (values need not be valid worlds)."""
    window = torch.rand(n, 8, 5, 5, generator=gen)
    facing = F.one_hot(torch.randint(0, 4, (n,), generator=gen), 4).float()
    inventory = torch.randint(0, 2, (n, 3), generator=gen).float()
    obs = {"window": window, "inventory": inventory, "facing": facing}
    if memory:
        obs["memory"] = torch.rand(n, 8, 13, 13, generator=gen)
    return obs


def reference_step(net, formula: Formula, obs: torch.Tensor, hidden: dict, out: dict):
    """One planner step for one formula, node by node with ``torch.gru_cell``.

    ``obs [D]``; ``hidden``/``out`` map post-order node index -> state (missing = zeros).
    Returns ``(logits [A], value [1], hidden', out')``.
    """
    c = net.config
    nodes: list[tuple[str, list[int]]] = []

    def build(node) -> int:
        ids = [build(ch) for ch in node.children]
        nodes.append((node.op, ids))
        return len(nodes) - 1

    build(formula)
    parent = {ch: i for i, (_, ids) in enumerate(nodes) for ch in ids}
    zeros_h, zeros_s = obs.new_zeros(c.rnn_hidden), obs.new_zeros(c.out_state)
    if c.memory_hidden:  # the shared memory encoding joins the observation
        mem = net.memory_encoder
        obs = torch.cat([obs[:c.obs_dim], torch.relu(mem.weight @ obs[c.obs_dim:] + mem.bias)])
    new_h, new_o = {}, {}
    for i, (op, ids) in enumerate(nodes):
        k = NODE_VOCAB.index(op)
        enc = torch.relu(net.obs_weight[k] @ obs + net.obs_bias[k])
        par = out.get(parent[i], zeros_s) if i in parent else zeros_s
        if ids:
            ko = k - net.op_offset
            kids = torch.cat([new_o[j] for j in ids])
            comb = net.combine_weight[ko, :, : kids.numel()] @ kids + net.combine_bias[ko]
            x = torch.cat([enc, comb, par])
            w_ih = torch.cat([net.gru_w_obs[k], net.gru_w_child[ko], net.gru_w_parent[k]], 1)
        else:
            x = torch.cat([enc, par])
            w_ih = torch.cat([net.gru_w_obs[k], net.gru_w_parent[k]], 1)
        h = torch.gru_cell(x[None], hidden.get(i, zeros_h)[None], w_ih, net.gru_w_hh[k],
                           net.gru_b_ih[k], net.gru_b_hh[k])[0]
        new_h[i] = h
        new_o[i] = net.out_weight[k] @ h + net.out_bias[k]
    root = new_h[len(nodes) - 1]
    return net.actor(root), net.critic(root), new_h, new_o
