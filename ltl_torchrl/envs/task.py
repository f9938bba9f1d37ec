"""``CraftTaskEnv``: the Craft world under an LTL_f task, the planner's training env
(docs/spec.md §2)."""

from __future__ import annotations

import random
import warnings
from collections.abc import Callable, Sequence

import torch
from tensordict import TensorDictBase
from torchrl.data.tensor_specs import Unbounded

from ltl_torchrl.envs import world as W
from ltl_torchrl.envs.craft import CraftEnv
from ltl_torchrl.envs.layout import sample
from ltl_torchrl.envs.maps import Map
from ltl_torchrl.envs.subgoals import TransitionTable, grow_rows
from ltl_torchrl.envs.tensordicts import (
    flat_rows,
    merge_rows,
    set_not_done,
    step_entries,
    to_tensordict,
    world_from_tensordict,
)
from ltl_torchrl.ltl import DFA, Formula, ground
from ltl_torchrl.ltl.symbols import BASE_ATOMS, LANDMARKS

FormulaSampler = Callable[[random.Random], Formula]


class CraftTaskEnv(CraftEnv):
    """:class:`~ltl_torchrl.envs.CraftEnv` where each episode carries an LTL_f formula.

    Every row gets a formula (from ``sampler(rng)``, or drawn uniformly from ``formulas``),
    grounded by default (each base atom ``p`` becomes ``closer_p U p``). The trace of the
    episode, step 0 included, is read by the formula's DFA one letter per step:

    - reward ``+1`` and ``terminated`` at the first step at which the trace so far satisfies
      the formula;
    - reward ``-1`` and ``terminated`` when the DFA proves it can no longer be satisfied, or at
      the horizon (20 steps) — the horizon is a failure of the task, so it terminates (no
      bootstrapping); ``truncated`` is also set there when the task is still open at the
      horizon, to tell time-outs apart (the Gymnasium env reports these as truncated only);
    - reward 0 otherwise.

    Potential-based reward shaping is a transform appended to the env:
    :class:`~ltl_torchrl.envs.transforms.RewardShaping`.

    New maps always contain the objects the formula names; a row whose formula is already
    satisfied or already dead at step 0 is redrawn (a new map each attempt, a new formula every
    ``formula_patience`` attempts when formulas are drawn, at most ``max_redraws`` attempts).
    Rows reset from given maps (``reset(maps=...)``, ``set_state=True``) are never redrawn.
    Formulas that no start can leave undecided are never drawn (e.g. ``G apple`` with
    ``ground=False``: no item is held at step 0); they stay usable through
    ``reset(formulas=...)``.

    Args:
        sampler (callable, optional): ``sampler(rng: random.Random) -> Formula``.

    Keyword Args:
        formulas (Formula or sequence of Formula, optional): drawn uniformly instead of a sampler.
        ground (bool, optional): ground the formulas (default ``True``; pass ``False`` for
            formulas that are already grounded or that speak of ``closer_*`` directly).
        max_redraws (int, optional): bound on the redraw attempts of a bad start (each
            attempt tries 8 maps). Default 20.
        formula_patience (int, optional): attempts before a drawn formula is redrawn too
            (default 2; a formula like ``G apple`` is dead at step 0 on every map).
        max_formulas (int, optional): bound on the formula registry (default 8192; ``None``:
            unbounded). Each distinct formula keeps its DFA and table rows for the life of the
            env (ids must stay valid for data in flight), so once a sampler has produced
            ``max_formulas`` distinct formulas, episodes draw uniformly from those.
        **kwargs: :class:`~ltl_torchrl.envs.CraftEnv` arguments (``batch_size``, ``device``,
            ``horizon``, ``place_prob``, ``one_hot_actions``, ``seed``).

    Keys, in addition to CraftEnv's:

    - ``formula_id`` ``[*B]`` int64 (observation and state): index into ``env.formulas`` (the
      formula as given) and ``env.task_formulas`` (the one checked: grounded if ``ground``).
      The planner builds its network from ``env.task_formulas[formula_id]``. The registry
      lives in the env object: ids are only meaningful for the env (process) that made them;
      envs built with the same ``formulas`` list (and no new formula) agree on them.
    - ``dfa_state`` ``[*B]`` int64 (observation and state): an opaque id of the (formula, DFA
      state) pair, into the env's transition table (``env.table``).

    Resets: as CraftEnv's, plus ``reset(formulas=[...])`` (one per row, or one per reset row)
    and ``reset(td, set_state=True)`` honouring ``td["formula_id"]`` when present (ids from
    :meth:`register`). ``reset(maps=ms, formulas=fs)`` replays a stored task.

    The DFA step is vectorised: a flat transition table over every (formula, state) met so
    far, indexed by ``row_start[dfa_state] + letter`` (``-1`` = not yet computed). Only the
    missing entries are computed in Python (from ``DFA.step``); after warm-up a step is pure
    tensor ops.

    Examples:
        >>> import torch
        >>> from ltl_torchrl.envs import CraftTaskEnv, Map
        >>> from ltl_torchrl.ltl import parse
        >>> env = CraftTaskEnv(formulas=[parse("F apple")], batch_size=[8], seed=0)
        >>> td = env.rollout(20, break_when_any_done=False)
        >>> td["next", "reward"].shape
        torch.Size([8, 20, 1])
        >>> env = CraftTaskEnv(formulas=[parse("F apple")])
        >>> m = Map(agent=(3, 3), facing="down", objects={"apple": (1, 3)})
        >>> td = env.reset(maps=[m])
        >>> for a in (1, 4):  # up, use
        ...     td["action"] = torch.tensor([a])
        ...     td = env.step(td)["next"]
        >>> td["reward"].item(), td["terminated"].item()
        (1.0, True)
    """

    CANDIDATES = 8  # maps drawn at once per start to find (rejection sampling)

    def __init__(
        self,
        sampler: FormulaSampler | None = None,
        *,
        formulas: Formula | Sequence[Formula] | None = None,
        ground: bool = True,
        max_redraws: int = 20,
        formula_patience: int = 2,
        max_formulas: int | None = 8192,
        **kwargs,
    ):
        if isinstance(formulas, Formula):
            formulas = [formulas]
        if sampler is not None and formulas is not None:
            raise ValueError("give a sampler or formulas, not both")
        self.sampler = sampler
        self._choices = None if formulas is None else list(formulas)
        self.ground = ground
        self.max_redraws = max_redraws
        self.formula_patience = formula_patience
        self.max_formulas = max_formulas
        self.formulas: list[Formula] = []
        self.task_formulas: list[Formula] = []
        self._ids: dict[Formula, int] = {}
        self._startable: list[bool] = []  # per formula id: see _can_start_undecided
        self._redraw_warned = False
        super().__init__(**kwargs)
        #: The transition table of every (formula, DFA state) met so far (``dfa_state`` indexes
        #: it); :class:`~ltl_torchrl.envs.transforms.RewardShaping` reads its subgoal rows.
        self.table = TransitionTable(self._world_device)
        self._required = torch.zeros(64, W.N_OBJECTS, dtype=torch.bool, device=self._world_device)
        for f in self._choices or ():
            self.register(f)
        if self._choices and not any(self._startable):
            raise ValueError(
                "no formula of `formulas` can start an episode undecided: each is satisfied "
                "or violated by every one-step trace (e.g. `G apple`)"
            )

    def _make_specs(self) -> None:
        super()._make_specs()
        B, d = self.batch_size, self.device
        for key in ("formula_id", "dfa_state"):
            spec = Unbounded(shape=B, dtype=torch.int64, device=d)
            self.full_observation_spec[key] = spec
            self.state_spec[key] = spec.clone()

    def _set_seed(self, seed: int | None) -> None:
        super()._set_seed(seed)
        self._rng = random.Random(seed)

    # ----------------------------------------------------------------------------------------
    # formulas

    def register(self, formula: Formula) -> int:
        """The ``formula_id`` of ``formula`` (added to the registry on first sight)."""
        fid = self._ids.get(formula)
        if fid is None:
            fid = self._ids[formula] = len(self.formulas)
            task = ground(formula) if self.ground else formula
            self.formulas.append(formula)
            self.task_formulas.append(task)
            self.table.add_formula(DFA(task))
            atoms = task.atoms()
            self._required = grow_rows(self._required, fid + 1, False)
            for k, a in enumerate(BASE_ATOMS):
                self._required[fid, k] = a in atoms or f"closer_{a}" in atoms
            self._startable.append(self._can_start_undecided(fid))
        return fid

    def _can_start_undecided(self, fid: int) -> bool:
        """Whether some start leaves formula ``fid`` undecided after step 0.

        At step 0 no item is held and every ``closer_*`` of the formula's (placed) objects is
        ``world.CLOSER_AT_START``; only the landmark atoms vary. A formula decided on all 8
        such letters (e.g. the ungrounded ``G apple``) can never be an episode's task.
        """
        landmarks = torch.tensor(
            [[(bits >> j) & 1 for j in range(len(LANDMARKS))] for bits in range(8)],
            dtype=torch.bool,
            device=self._world_device,
        )
        props = torch.zeros(8, W.N_PROPOSITIONS, dtype=torch.bool, device=self._world_device)
        props[:, W.N_ITEMS : W.N_OBJECTS] = landmarks
        props[:, W.N_OBJECTS :] = W.CLOSER_AT_START
        ids = torch.full((8,), fid, dtype=torch.int64, device=self._world_device)
        t = self.table
        state = t.step(t.initial[ids], t.letters(ids, props))
        return bool((~(t.accepting[state] | t.dead[state])).any())

    def _draw_one(self) -> int:
        """One formula id from the sampler (or the choices), skipping formulas that can
        never start undecided (bounded tries)."""
        full = self.max_formulas is not None and len(self.formulas) >= self.max_formulas
        for _ in range(100):
            if self.sampler is not None and full:
                fid = self._rng.randrange(len(self.formulas))
            elif self.sampler is not None:
                fid = self.register(self.sampler(self._rng))
            elif self._choices:
                fid = self.register(self._rng.choice(self._choices))
            else:
                raise RuntimeError(
                    "CraftTaskEnv has no formula source: pass a sampler or formulas to the "
                    "constructor, or reset(formulas=...)"
                )
            if self._startable[fid]:
                break
        return fid

    def _draw_ids(self, k: int) -> torch.Tensor:
        ids = [self._draw_one() for _ in range(k)]
        return torch.tensor(ids, dtype=torch.int64, device=self._world_device)

    # ----------------------------------------------------------------------------------------
    # EnvBase API

    def _step(self, tensordict: TensorDictBase) -> TensorDictBase:
        n, nb = tensordict.batch_size.numel(), tensordict.batch_dims
        world, obs = W.step(world_from_tensordict(tensordict), self._action_rows(tensordict))
        formula_id = flat_rows(tensordict.get("formula_id"), n, nb)
        state = flat_rows(tensordict.get("dfa_state"), n, nb)
        state = self.table.step(state, self.table.letters(formula_id, obs.propositions))
        success, dead = self.table.accepting[state], self.table.dead[state]
        timeout = world.steps >= self.horizon
        failure = ~success & (dead | timeout)
        reward = success.to(torch.float32) - failure.to(torch.float32)
        done = success | failure
        entries = step_entries(reward, done, failure & ~dead)  # time-outs: task still open
        entries.update(formula_id=formula_id, dfa_state=state)
        entries.update(self._memory_entries(world, tensordict))
        return to_tensordict(world, obs, tensordict.batch_size, self.device, entries)

    def _reset(
        self,
        tensordict: TensorDictBase | None = None,
        *,
        set_state: bool = False,
        maps: Sequence[Map] | None = None,
        formulas: Sequence[Formula] | None = None,
        **kwargs,
    ) -> TensorDictBase:
        batch, rows = self._reset_rows(tensordict, maps if maps is not None else formulas)
        n = batch.numel()
        k = n if rows is None else rows.numel()
        given_ids = set_state and tensordict is not None and "formula_id" in tensordict.keys()
        draw = formulas is None and not given_ids
        if formulas is not None:
            formulas = _per_reset_row(formulas, n, rows, "formulas")
            formula_id = torch.tensor(
                [self.register(f) for f in formulas], dtype=torch.int64, device=self._world_device
            )
        elif given_ids:
            formula_id = flat_rows(tensordict.get("formula_id"), n, len(batch))
            formula_id = formula_id if rows is None else formula_id.index_select(0, rows)
        else:
            formula_id = self._draw_ids(k)

        if maps is not None or set_state:  # given maps are never redrawn
            world, obs = self._start_rows(tensordict, batch, rows, set_state, maps, None)
            state = self._start_states(formula_id, obs)
        else:
            world, obs, formula_id, state = self._sample_starts(formula_id, draw)

        extra = {"formula_id": formula_id, "dfa_state": state, **self._memory_entries(world)}
        out = merge_rows(tensordict, batch, rows, world, obs, self.device, extra)
        return set_not_done(out)

    # ----------------------------------------------------------------------------------------
    # helpers

    def _start_states(self, formula_id: torch.Tensor, obs: W.Observation) -> torch.Tensor:
        """DFA states after reading step 0."""
        t = self.table
        return t.step(t.initial[formula_id], t.letters(formula_id, obs.propositions))

    def _sample_starts(self, formula_id: torch.Tensor, draw_formulas: bool):
        """Sampled step-0 worlds for ``formula_id [k]`` that leave the task undecided.

        Each attempt draws ``CANDIDATES`` maps per row still to fill and keeps the first whose
        start is neither satisfied nor dead; every ``formula_patience``-th attempt also draws
        a new formula for those rows (when formulas are drawn). After ``max_redraws``
        attempts, the rows left keep a decided start (with a warning).
        """
        t, c = self.table, self.CANDIDATES
        todo = torch.arange(formula_id.numel(), device=formula_id.device)  # rows to fill
        world = obs = state = None
        for attempt in range(self.max_redraws + 1):
            m = todo.numel()
            ids = formula_id.index_select(0, todo)
            if draw_formulas and attempt and attempt % self.formula_patience == 0:
                ids = self._draw_ids(m)
            ids = ids.repeat_interleave(c)  # [m * c] candidates
            w, o = sample(m * c, self._generator, self._required[ids], self.place_prob)
            s = self._start_states(ids, o)
            good = ~(t.accepting[s] | t.dead[s]).view(m, c)
            pick = torch.arange(m, device=todo.device) * c + good.to(torch.uint8).argmax(1)

            def take(x, pick=pick):
                return x.index_select(0, pick)

            if world is None:  # first attempt: every row
                world, obs = W.World(*map(take, w)), W.Observation(*map(take, o))
                formula_id, state = take(ids), take(s)
            else:

                def put(x, y, todo=todo, take=take):
                    return x.index_copy(0, todo, take(y))

                world, obs = W.World(*map(put, world, w)), W.Observation(*map(put, obs, o))
                formula_id, state = put(formula_id, ids), put(state, s)
            todo = todo[~good.any(1)]
            if todo.numel() == 0:
                return world, obs, formula_id, state
        if not self._redraw_warned:
            self._redraw_warned = True
            warnings.warn(
                f"CraftTaskEnv: some episodes start decided after {self.max_redraws} redraws "
                "(formula satisfied or unsatisfiable at step 0); keeping them",
                stacklevel=3,
            )
        return world, obs, formula_id, state


def _per_reset_row(values: Sequence, n: int, rows: torch.Tensor | None, what: str) -> list:
    """``values`` given one per row (``n``) or one per reset row, as a list per reset row."""
    k = n if rows is None else rows.numel()
    if len(values) == n and k != n:
        return [values[i] for i in rows.tolist()]
    if len(values) != k:
        raise ValueError(f"got {len(values)} {what} for {k} reset rows of a batch of {n}")
    return list(values)
