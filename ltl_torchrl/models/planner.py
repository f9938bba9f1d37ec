"""The compositional recurrent planner of Kuo, Katz & Barbu (2020), batched over different trees.

The network is assembled per formula from its (grounded) syntax tree (docs/spec.md §4.1): one
module per node type (each of the 12 propositions, each operator of
:data:`~ltl_torchrl.envs.formula_tensors.NODE_VOCAB`), weights shared across occurrences, a
recurrent state per tree node. Per node and step, as in the released code::

    enc    = relu(W_obs[k] · obs + b_obs[k])                       # [Ho]   Ho = obs_hidden
    kids   = W_comb[k] · [out_c1, out_c2] + b_comb[k]              # [S]    operators only,
                                                                    #        children of step t
    x      = [enc, kids, out_parent(t-1)]                          #        (atoms: [enc, parent])
    h      = GRUCell[k](x, h(t-1))                                  # [G]    G = rnn_hidden
    out    = W_out[k] · h + b_out[k]                                # [S]    S = out_state

Children are computed before their parents; the root's ``h`` is the *embedding* that a shared
actor head (``Linear(G, 5)``) and critic head (``Linear(G, 1)``) read.

Batching. Rows of a batch carry different trees, padded to ``M`` nodes (the post-order tensors of
:func:`~ltl_torchrl.envs.formula_tensors.tree_tensors`). Per-type parameters are stacked along a
leading type axis ``K``. One step is a number of tensor operations that depends on the node types
and tree heights present, never on the number of rows or nodes:

1. the observation encoding and its GRU input projection are computed once per distinct
   (type, row) pair, one matmul pair per type, and gathered per node (a type occurring several
   times in a tree, such as ``U`` after grounding, is encoded once);
2. the valid nodes are sorted by ``(height, type)``; every level of the batch is one slice and
   every (level, type) group a contiguous sub-slice, run with that type's weights;
3. the GRU gate arithmetic runs once per level; out-states are written into a buffer that the
   next levels gather their children from.

Two execution modes, as TorchRL's ``LSTMModule``: *sequential* (one step, any batch shape; used by
collectors and for values from stored states) and *recurrent* (``[N, T]`` tensordicts unrolled
over ``T`` from the state stored at ``t = 0``, resetting where ``is_init``; used by losses).
Select with :class:`torchrl.modules.set_recurrent_mode` or ``default_recurrent_mode``.

The TorchRL modules around this network (trunk, primer, actor-critic) are in
:mod:`ltl_torchrl.models.planner_modules`, its architecture record and tensordict keys in
:mod:`ltl_torchrl.models.planner_arch`, its files in :mod:`ltl_torchrl.models.planner_checkpoint`.
"""

from __future__ import annotations

import dataclasses
from collections.abc import Mapping
from typing import Any

import torch
import torch.nn.functional as F
from torch import Tensor, nn

from ltl_torchrl.envs.formula_tensors import ARITY
from ltl_torchrl.models.planner_arch import (
    MEMORY_DIM,
    TREE_FIELDS,
    PlannerConfig,
    check_architecture,
)
from ltl_torchrl.models.planner_schedule import PerType, Schedule, cat_rows

__all__ = ["CompositionalPlanner"]


class CompositionalPlanner(nn.Module):
    """The planner network: per-node-type modules, stacked along a leading type axis ``K``.

    Args:
        config: a :class:`PlannerConfig`; keyword arguments override its fields
            (``CompositionalPlanner(obs_hidden=32)``).
        device: where the parameters live.

    Parameters (``K`` node types, ``K_op`` of them operators, which come last in the vocabulary):
    ``obs_weight [K, Ho, D]``, ``obs_bias [K, Ho]``, ``gru_w_obs [K, 3G, Ho]``,
    ``gru_w_parent [K, 3G, S]``, ``gru_w_child [K_op, 3G, S]``, ``gru_b_ih``/``gru_b_hh [K, 3G]``,
    ``gru_w_hh [K, 3G, G]``, ``combine_weight [K_op, S, 2S]`` (unary operators use the first
    ``S`` columns; the rest stay zero), ``combine_bias [K_op, S]``, ``out_weight [K, S, G]``,
    ``out_bias [K, S]``; ``actor`` ``Linear(G, A)`` and ``critic`` ``Linear(G, 1)``. The GRU
    input of type ``k`` is ``[enc, kids, parent]`` with ``W_ih = [gru_w_obs[k], gru_w_child[k],
    gru_w_parent[k]]`` in PyTorch's ``(r, z, n)`` gate layout. Initialisation follows the released
    code: PyTorch defaults for the linear layers, orthogonal GRU weights with zero biases, and
    an orthogonal actor head with gain 0.01.
    """

    def __init__(self, config: PlannerConfig | None = None, *,
                 device: torch.device | str | None = None, **overrides: Any):
        super().__init__()
        config = dataclasses.replace(config or PlannerConfig(), **overrides)
        self.config = config
        vocab = config.node_vocab
        arity = [ARITY[t] for t in vocab]
        n_atoms = sum(a == 0 for a in arity)
        if any(a != 0 for a in arity[:n_atoms]) or any(a == 0 for a in arity[n_atoms:]):
            raise ValueError(f"node_vocab must list atoms before operators, got {vocab}")
        self.arity = arity
        self.op_offset = n_atoms
        k, k_op = len(vocab), len(vocab) - n_atoms
        d, ho = config.obs_dim, config.obs_hidden
        g, s = config.rnn_hidden, config.out_state

        def p(*shape: int) -> nn.Parameter:
            return nn.Parameter(torch.empty(*shape, device=device))

        self.memory_encoder = (
            nn.Linear(MEMORY_DIM, config.memory_hidden, device=device)
            if config.memory_hidden else None
        )
        self.obs_weight, self.obs_bias = p(k, ho, d + config.memory_hidden), p(k, ho)
        self.gru_w_obs, self.gru_w_parent, self.gru_w_child = p(k, 3 * g, ho), p(k, 3 * g, s), \
            p(k_op, 3 * g, s)
        self.gru_b_ih, self.gru_w_hh, self.gru_b_hh = p(k, 3 * g), p(k, 3 * g, g), p(k, 3 * g)
        self.combine_weight, self.combine_bias = p(k_op, s, 2 * s), p(k_op, s)
        self.out_weight, self.out_bias = p(k, s, g), p(k, s)
        self.actor = nn.Linear(g, config.num_actions, device=device)
        self.critic = nn.Linear(g, 1, device=device)
        self.reset_parameters()

    # ------------------------------------------------------------------ parameters
    @torch.no_grad()
    def reset_parameters(self) -> None:
        c = self.config
        s, g = c.out_state, c.rnn_hidden
        dev = self.obs_weight.device
        for k, a in enumerate(self.arity):
            lin = nn.Linear(c.obs_dim + c.memory_hidden, c.obs_hidden, device=dev)
            self.obs_weight[k].copy_(lin.weight)
            self.obs_bias[k].copy_(lin.bias)
            w_ih = torch.empty(3 * g, c.obs_hidden + s * (2 if a else 1), device=dev)
            nn.init.orthogonal_(w_ih)
            self.gru_w_obs[k].copy_(w_ih[:, : c.obs_hidden])
            self.gru_w_parent[k].copy_(w_ih[:, -s:])
            nn.init.orthogonal_(self.gru_w_hh[k])
            if a:
                ko = k - self.op_offset
                self.gru_w_child[ko].copy_(w_ih[:, c.obs_hidden: c.obs_hidden + s])
                comb = nn.Linear(a * s, s, device=dev)
                self.combine_weight[ko].zero_()
                self.combine_weight[ko, :, : a * s].copy_(comb.weight)
                self.combine_bias[ko].copy_(comb.bias)
            out = nn.Linear(g, s, device=dev)
            self.out_weight[k].copy_(out.weight)
            self.out_bias[k].copy_(out.bias)
        self.gru_b_ih.zero_()
        self.gru_b_hh.zero_()
        nn.init.orthogonal_(self.actor.weight, gain=0.01)
        self.actor.bias.zero_()
        self.critic.reset_parameters()
        if self.memory_encoder is not None:
            self.memory_encoder.reset_parameters()

    def get_extra_state(self) -> dict[str, Any]:
        return {"planner_config": self.config.to_dict()}

    def set_extra_state(self, state: Any) -> None:
        if isinstance(state, Mapping) and "planner_config" in state:
            check_architecture(PlannerConfig.from_dict(state["planner_config"]), self.config)

    def load_state_dict(self, state_dict: Mapping[str, Any], strict: bool = True,
                        assign: bool = False):
        """As :meth:`torch.nn.Module.load_state_dict`, after checking the architecture.

        Raises:
            ValueError: if the stored ``planner_config`` or a parameter shape disagrees with this
                planner (nothing is loaded then).
        """
        extra = state_dict.get("_extra_state")
        if isinstance(extra, Mapping) and "planner_config" in extra:
            check_architecture(PlannerConfig.from_dict(extra["planner_config"]), self.config)
        own = self.state_dict()
        bad = [
            f"{name}: stored {tuple(v.shape)}, planner has {tuple(own[name].shape)}"
            for name, v in state_dict.items()
            if name in own and isinstance(v, Tensor) and v.shape != own[name].shape
        ]
        if bad:
            raise ValueError(
                "state_dict is from a planner with another architecture "
                f"(this one: {self.config.architecture()}); mismatched parameters: "
                + "; ".join(bad)
            )
        return super().load_state_dict(state_dict, strict=strict, assign=assign)

    # ------------------------------------------------------------------ computation
    @property
    def device(self) -> torch.device:
        return self.obs_weight.device

    @property
    def uses_memory(self) -> bool:
        """Whether the planner reads the memory observation (``memory_hidden > 0``)."""
        return self.memory_encoder is not None

    @property
    def input_dim(self) -> int:
        """Features of the flattened observation it reads: 207, or 207 + 1352 with memory."""
        return self.config.obs_dim + (MEMORY_DIM if self.uses_memory else 0)

    def features(self, obs: Tensor) -> Tensor:
        """What the per-type encoders read: ``obs [N, D]`` itself, or its first ``obs_dim``
        features beside the encoded memory (one matmul for all rows)."""
        if obs.shape[-1] != self.input_dim:
            memory = "with" if self.uses_memory else "without"
            raise ValueError(
                f"this planner ({memory} memory) reads {self.input_dim} observation features, "
                f"got {obs.shape[-1]}: build the env with memory={self.uses_memory}"
            )
        if not self.uses_memory:
            return obs
        d = self.config.obs_dim
        return torch.cat([obs[:, :d], torch.relu(self.memory_encoder(obs[:, d:]))], -1)

    def per_type(self) -> PerType:
        """The stacked parameters split by type (``unbind``), for one or more steps.

        Indexing a stacked parameter per group would cost a full-size gradient per use in the
        backward pass; one ``unbind`` per forward costs one.
        """
        return PerType(*(getattr(self, name).unbind(0) for name in PerType._fields))

    def obs_gates(self, obs: Tensor, sched: Schedule, w: PerType | None = None) -> Tensor:
        """The GRU input gates from the observation, per node: ``[N, D] -> [n, 3G]``.

        ``gru_w_obs[k] · relu(obs_weight[k] · obs + obs_bias[k]) + gru_b_ih[k]``, computed once
        per distinct (type, row) pair, one matmul pair per node type.
        """
        w = w or self.per_type()
        obs = self.features(obs)
        parts = []
        for k, lo, hi in sched.pair_groups:
            rows = obs.index_select(0, sched.pair_row[lo:hi])
            enc = torch.relu(F.linear(rows, w.obs_weight[k], w.obs_bias[k]))
            parts.append(F.linear(enc, w.gru_w_obs[k], w.gru_b_ih[k]))
        gates = torch.cat(parts) if len(parts) > 1 else parts[0]
        return gates.index_select(0, sched.node_pair)

    def schedule(self, op: Tensor, children: Tensor, parent: Tensor, height: Tensor,
                 num_nodes: Tensor) -> Schedule:
        """The evaluation order of a batch of trees (reusable while the trees do not change)."""
        return Schedule(op, children, parent, height, num_nodes, len(self.arity))

    def step(self, obs: Tensor, sched: Schedule, hidden: Tensor | None = None,
             out: Tensor | None = None, is_init: Tensor | None = None,
             w: PerType | None = None) -> tuple[Tensor, Tensor, Tensor]:
        """One step for ``N`` rows.

        Args:
            obs: ``[N, D]`` flattened observations (:func:`flatten_observation`).
            sched: the rows' trees, from :meth:`schedule`.
            hidden, out: the state after the previous step, ``[N, M, G]`` and ``[N, M, S]``
                (``None``: zeros).
            is_init: ``[N]`` or ``[N, 1]`` bool; the state of those rows is zeroed first.
            w: :meth:`per_type` (reuse it over the steps of one forward pass).

        Returns:
            ``(embedding [N, G], hidden [N, M, G], out [N, M, S])``.
        """
        c = self.config
        g, s = c.rnn_hidden, c.out_state
        n_rows, m = sched.shape
        w = w or self.per_type()
        if hidden is None:
            hidden = obs.new_zeros(n_rows, m, g)
        if out is None:
            out = obs.new_zeros(n_rows, m, s)
        if is_init is not None:
            keep = ~is_init.reshape(n_rows, 1, 1)
            hidden = torch.where(keep, hidden, 0.0)
            out = torch.where(keep, out, 0.0)
        if c.detach_state:
            hidden, out = hidden.detach(), out.detach()
        n = sched.n
        h_prev = hidden.reshape(n_rows * m, g).index_select(0, sched.idx)  # [n, G]
        out_prev = torch.cat([out.reshape(n_rows * m, s), out.new_zeros(1, s)])
        par = out_prev.index_select(0, sched.parent_flat)  # [n, S]  parent out-state at t-1
        gi_obs = self.obs_gates(obs, sched, w)  # [n, 3G]
        # per-group chunks by split, not slicing: one gradient buffer per tensor, not per group
        sizes = sched.group_sizes
        gi_obs_g, par_g, h_prev_g = gi_obs.split(sizes), par.split(sizes), h_prev.split(sizes)
        out_buf = obs.new_zeros(n + 1, s)  # out-states of step t, sorted order; row n = zeros
        hs = []
        j = 0  # index of the level's first group
        for a, b, groups in sched.levels:
            level_sizes = sizes[j: j + len(groups)]
            if self.arity[groups[0][0]]:  # above the leaves every node is an operator
                kids = out_buf.index_select(0, sched.child_pos[a:b].reshape(-1))
                kids_g = kids.view(b - a, 2 * s).split(level_sizes)
            gi_parts, gh_parts = [], []
            for q, (k, _, _) in enumerate(groups):
                gi = torch.addmm(gi_obs_g[j + q], par_g[j + q], w.gru_w_parent[k].t())
                if self.arity[k]:
                    ko = k - self.op_offset
                    comb = F.linear(kids_g[q], w.combine_weight[ko], w.combine_bias[ko])
                    gi = torch.addmm(gi, comb, w.gru_w_child[ko].t())
                gi_parts.append(gi)
                gh_parts.append(F.linear(h_prev_g[j + q], w.gru_w_hh[k], w.gru_b_hh[k]))
            h_old = cat_rows(h_prev_g[j: j + len(groups)])
            i_r, i_z, i_n = cat_rows(gi_parts).chunk(3, dim=1)
            h_r, h_z, h_n = cat_rows(gh_parts).chunk(3, dim=1)
            r = torch.sigmoid(i_r + h_r)
            z = torch.sigmoid(i_z + h_z)
            cand = torch.tanh(i_n + r * h_n)
            h_new = cand + z * (h_old - cand)  # (1 - z) * cand + z * h
            outs = [
                F.linear(h, w.out_weight[k], w.out_bias[k])
                for h, (k, _, _) in zip(h_new.split(level_sizes), groups, strict=True)
            ]
            out_buf[a:b] = cat_rows(outs)
            hs.append(h_new)
            j += len(groups)
        h_buf = torch.cat([*hs, obs.new_zeros(1, g)])  # row n = zeros, for padding
        new_hidden = h_buf.index_select(0, sched.inv).view(n_rows, m, g)
        new_out = out_buf.index_select(0, sched.inv).view(n_rows, m, s)
        return h_buf.index_select(0, sched.root_pos), new_hidden, new_out

    def heads(self, embedding: Tensor) -> tuple[Tensor, Tensor]:
        """``(logits [*, A], state_value [*, 1])`` from root embeddings ``[*, G]``."""
        return self.actor(embedding), self.critic(embedding)

    def unroll(self, obs: Tensor, tree: Mapping[str, Tensor], hidden: Tensor | None = None,
               out: Tensor | None = None, is_init: Tensor | None = None,
               return_states: bool = True) -> tuple[Tensor, Tensor | None, Tensor | None]:
        """Sequence mode: unroll over ``T`` from the state before step 0.

        Args:
            obs: ``[N, T, D]`` flattened observations.
            tree: the ``"formula"`` fields, each ``[N, T, ...]``.
            hidden, out: state before step 0, ``[N, M, G]`` / ``[N, M, S]`` (``None``: zeros).
            is_init: ``[N, T]`` (or ``[N, T, 1]``) bool; the state is zeroed where set.
            return_states: also return the state after every step.

        Returns:
            ``embedding [N, T, G]`` and, if ``return_states``, ``hidden [N, T, M, G]`` and
            ``out [N, T, M, S]`` (the state *after* each step, i.e. the ``("next", ...)`` state).
        """
        n_rows, t_len = obs.shape[:2]
        if is_init is not None:
            is_init = is_init.reshape(n_rows, t_len)
        fields = [tree[f] for f in TREE_FIELDS]
        embs, hs, os_ = [], [], []
        w = self.per_type()
        sched = None
        prev = None
        for t in range(t_len):
            cur = [f[:, t] for f in fields]
            if sched is None or not all(torch.equal(x, y) for x, y in zip(cur, prev, strict=True)):
                sched = self.schedule(*cur)
            prev = cur
            emb, hidden, out = self.step(
                obs[:, t], sched, hidden, out, None if is_init is None else is_init[:, t], w
            )
            embs.append(emb)
            if return_states:
                hs.append(hidden)
                os_.append(out)
        emb = torch.stack(embs, 1)
        if not return_states:
            return emb, None, None
        return emb, torch.stack(hs, 1), torch.stack(os_, 1)

    def forward(self, obs: Tensor, tree: Mapping[str, Tensor], hidden: Tensor | None = None,
                out: Tensor | None = None, is_init: Tensor | None = None
                ) -> tuple[Tensor, Tensor, Tensor, Tensor]:
        """One step on plain tensors: ``(logits [N, A], value [N, 1], hidden, out)``.

        ``obs [N, D]``, ``tree`` the ``"formula"`` fields ``[N, ...]``; see :meth:`step`.
        """
        sched = self.schedule(*(tree[f] for f in TREE_FIELDS))
        emb, hidden, out = self.step(obs, sched, hidden, out, is_init)
        logits, value = self.heads(emb)
        return logits, value, hidden, out
