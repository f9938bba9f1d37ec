"""``ParseEnv``: parsing as a one-step TorchRL env (a command in, a whole formula as the action).

Design choice — one step, the whole post-order token sequence is the action:

- The reward ``R(z, E)`` (docs/spec.md §5) is defined only for a complete formula, so a token-level
  env would return ``L - 1`` zero rewards and one real one; nothing is gained by bootstrapping
  over a prefix, and an env step per token would run Python parsing once per token.
- A policy whose distribution samples a sequence autoregressively and teacher-forces in
  ``log_prob`` (``models.parser_actor.FormulaDistribution``) fits every TorchRL loss that calls
  ``actor.get_dist(td).log_prob(action)`` (REINFORCE, PPO-style, custom IML losses): masking
  and ε-dithering live in the distribution; the env only checks and scores.
- All commands (and all K samples per command, a batch dimension: ``batch_size=[B, K]``)
  decode in lock-step inside the policy, and the scorer sees the whole batch in one call.

The validity mask is still part of the action space: :class:`~.formula_mask.FormulaMask`
(used by the decoders) and :meth:`ParseEnv.rand_action` (a uniformly drawn valid formula: the
Random baseline). This layer never imports models: the planner-based scorer is injected.
"""

from __future__ import annotations

from collections.abc import Callable, Collection, Sequence

import torch
from tensordict import TensorDict, TensorDictBase
from torchrl.data.tensor_specs import Binary, Bounded, Categorical, Composite, Unbounded
from torchrl.envs.common import EnvBase

from ltl_torchrl.envs.formula_mask import FormulaMask, random_formulas
from ltl_torchrl.ltl import Formula, LTLSyntaxError, accepts, dfa_for, ground
from ltl_torchrl.ltl.tokens import PAD, Vocabulary

Trace = Sequence[Collection[str]]
Scorer = Callable[[Sequence[int], Sequence[Formula]], "Sequence[float] | torch.Tensor"]


def accepts_all(formula: Formula, traces: Sequence[Trace]) -> bool:
    """Whether the grounding of ``formula`` accepts every demonstration trace (Exec,
    docs/spec.md §6)."""
    g = ground(formula)
    return all(accepts(g, trace) for trace in traces)


def accepts_early(formula: Formula, traces: Sequence[Trace]) -> bool:
    """Whether the grounding of ``formula`` accepts a proper prefix of some trace: an episode
    under it would have ended there (docs/spec.md §2), before the demonstration did.

    >>> from ltl_torchrl.ltl import parse
    >>> trace = [set(), {"tree", "closer_tree"}, {"tree"}]
    >>> accepts_all(parse("F tree"), [trace]), accepts_early(parse("F tree"), [trace])
    (True, True)
    """
    dfa = dfa_for(ground(formula))
    return any(any(dfa.run(trace[:-1])) for trace in traces)


class FormulaRewards:
    """``R(z, E)`` for (command index, formula) pairs: acceptance first, then a scorer, cached.

    ``R = 0`` when the formula is missing (``None``, e.g. invalid tokens) or when its grounding
    rejects one of the command's demonstration traces — the scorer is not called (short
    circuit). Otherwise ``R = scorer(commands, formulas)``, called once per batch with the
    accepted pairs not seen before (the planner-based likelihood: mean over demos of mean over
    steps of ``p(y_j | z, y_<j, e)``, see ``models.reward.PlannerScorer``); with
    ``scorer=None`` an accepted formula earns 1. Two factors beyond docs/spec.md §5 multiply it:
    ``early_factor`` when the formula already accepts a proper prefix of some demonstration
    (:func:`accepts_early`; the demonstrations are episodes, which end as soon as the formula
    holds; 0 rewards only formulas first satisfied where every demonstration ends), and
    ``size_decay ** z.size`` (tokens), a simplicity prior. Both default to 1 (off).

    With ``cache=True`` every (command, formula) pair is evaluated once, ever (repeats within a
    batch included); ``cache=False`` checks and scores every row. ``scored`` counts the pairs
    sent to the scorer, ``scorer_calls`` the calls, ``hits`` the answers from the cache.

    >>> from ltl_torchrl.ltl import parse
    >>> r = FormulaRewards([[[set(), {"apple", "closer_apple"}]]])
    >>> r([0, 0], [parse("F apple"), parse("G flag")]).tolist()
    [1.0, 0.0]
    """

    def __init__(self, traces: Sequence[Sequence[Trace]], scorer: Scorer | None = None, *,
                 cache: bool = True, early_factor: float = 1.0, size_decay: float = 1.0):
        if not 0 <= early_factor <= 1:
            raise ValueError(f"early_factor must be in [0, 1], got {early_factor}")
        if not 0 < size_decay <= 1:
            raise ValueError(f"size_decay must be in (0, 1], got {size_decay}")
        self.traces = [[tuple(frozenset(s) for s in tr) for tr in demos] for demos in traces]
        self.scorer, self.use_cache = scorer, cache
        self.early_factor, self.size_decay = early_factor, size_decay
        self.cache: dict[tuple[int, Formula], float] = {}
        self._accepted: dict[tuple[int, Formula], bool] = {}
        self.scorer_calls = self.scored = self.hits = 0

    def __len__(self) -> int:
        return len(self.traces)

    def accepted(self, command: int, formula: Formula) -> bool:
        key = (command, formula)
        ok = self._accepted.get(key)
        if ok is None:
            ok = accepts_all(formula, self.traces[command])
            if self.use_cache:
                self._accepted[key] = ok
        return ok

    def factor(self, command: int, formula: Formula) -> float:
        """What multiplies the scorer's value: 0 if rejected, else the two factors (class doc)."""
        if not self.accepted(command, formula):
            return 0.0
        f = self.size_decay ** formula.size
        if self.early_factor < 1 and accepts_early(formula, self.traces[command]):
            f *= self.early_factor
        return f

    def __call__(self, commands: Sequence[int], formulas: Sequence[Formula | None]
                 ) -> torch.Tensor:
        """``[N]`` float32 rewards."""
        out = [0.0] * len(formulas)
        pending: list[tuple[int, Formula]] = []  # pairs for the scorer, in first-seen order
        slots: list[list[int]] = []  # rows that take each pending pair's value
        where: dict[tuple[int, Formula], int] = {}
        factors: list[float] = []  # factor() of each pending pair
        for i, (c, f) in enumerate(zip(commands, formulas, strict=True)):
            if f is None:
                continue
            key = (int(c), f)
            if self.use_cache and key in self.cache:
                out[i] = self.cache[key]
                self.hits += 1
            elif self.use_cache and key in where:
                slots[where[key]].append(i)
            elif (factor := self.factor(*key)) > 0:
                where[key] = len(pending)
                pending.append(key)
                slots.append([i])
                factors.append(factor)
            elif self.use_cache:
                self.cache[key] = 0.0
        if pending:
            if self.scorer is None:
                values = [1.0] * len(pending)
            else:
                self.scorer_calls += 1
                self.scored += len(pending)
                values = self.scorer([c for c, _ in pending], [f for _, f in pending])
                values = torch.as_tensor(values, dtype=torch.float32).reshape(-1).tolist()
            for key, rows, v, factor in zip(pending, slots, values, factors, strict=True):
                v *= factor
                if self.use_cache:
                    self.cache[key] = float(v)
                for i in rows:
                    out[i] = float(v)
        return torch.tensor(out, dtype=torch.float32)


class ParseEnv(EnvBase):
    """One command per episode; the action is a whole post-order formula; one step, then done.

    Args:
        tokens: the commands' word ids (one list per command, e.g. ``WordVocab.encode``;
            each non-empty), padded here to ``T`` = the longest.
        rewards: a :class:`FormulaRewards` (or any ``(commands, formulas) -> [N]`` callable).

    Keyword Args:
        vocab (ltl.Vocabulary): formula token ids (default: the paper's formalism).
        max_len (int): formula length budget (tokens, EOS excluded); actions have
            ``max_len + 1`` ids. Default 20.
        batch_size: ``[B]`` (one formula per command) or ``[B, K]`` (K formulas per command:
            the first dimension picks commands, the others repeat them). Default ``()``: the
            env is stateless (``batch_locked=False``), so ``reset(TensorDict(command=ids,
            batch_size=...))`` runs any batch.
        shuffle (bool): commands come in a fresh random order every pass (default ``True``;
            ``False``: in order, cyclically). ``reset(td)`` with a ``command`` entry picks them.
        seed (int): seed of the command order and of :meth:`rand_action`.
        commands: the command indices this env draws (default all): a collector worker's
            shard, so that the workers of one epoch see every command at least once between
            them.

    Keys (``*B`` the batch shape, ``V = len(vocab)``):

    ============  ===================  ===================================================
    ``tokens``    ``[*B, T]`` int64    the command's word ids, PAD (0) after ``length``
    ``length``    ``[*B]`` int64       number of word ids
    ``command``   ``[*B]`` int64       index of the command (observation and state)
    ``accepted``  ``[*B, 1]`` bool     (after the step) every demo trace satisfies the formula
    ``action``    ``[*B, L+1]`` int64  post-order formula ids, EOS then PAD
    ``reward``    ``[*B, 1]`` float    ``R(z, E)``; 0 for invalid token sequences
    ============  ===================  ===================================================

    Examples:
        >>> from ltl_torchrl.ltl import parse
        >>> rewards = FormulaRewards([[[set(), {"apple", "closer_apple"}]]] * 2)
        >>> env = ParseEnv([[5, 6, 2], [7, 2]], rewards, batch_size=[2, 4], seed=0)
        >>> td = env.rand_step(env.reset())
        >>> td["next", "reward"].shape, td["action"].shape
        (torch.Size([2, 4, 1]), torch.Size([2, 4, 21]))
        >>> env = ParseEnv([[5, 6, 2], [7, 2]], rewards)  # stateless: any batch
        >>> td = env.reset(TensorDict(command=torch.tensor([0]), batch_size=[1]))
        >>> td["action"] = torch.tensor([env.vocab.encode(parse("F apple"))
        ...                              + [0] * (env.max_len + 1 - 3)])
        >>> env.step(td)["next", "reward"].item()
        1.0
    """

    batch_locked = False

    def __init__(self, tokens: Sequence[Sequence[int]], rewards: FormulaRewards | Scorer, *,
                 vocab: Vocabulary | None = None, max_len: int = 20,
                 batch_size: int | Sequence[int] = (), shuffle: bool = True,
                 seed: int | None = None, device: torch.device | str | None = None,
                 commands: Sequence[int] | None = None):
        if isinstance(batch_size, int):
            batch_size = (batch_size,)
        super().__init__(device=device, batch_size=torch.Size(batch_size))
        if not tokens or any(len(t) == 0 for t in tokens):
            raise ValueError("every command needs at least one token id (WordVocab adds EOS)")
        self.vocab = vocab or Vocabulary()
        self.max_len = int(max_len)
        self.mask = FormulaMask(self.vocab, self.max_len)
        self.rewards, self.shuffle = rewards, shuffle
        width = max(map(len, tokens))
        self.tokens = torch.full((len(tokens), width), PAD, dtype=torch.int64)
        for i, t in enumerate(tokens):
            self.tokens[i, : len(t)] = torch.as_tensor(t, dtype=torch.int64)
        self.lengths = torch.tensor([len(t) for t in tokens], dtype=torch.int64)
        self.pool = torch.arange(len(tokens)) if commands is None else torch.tensor(
            sorted(set(commands)), dtype=torch.int64)
        if not len(self.pool) or not 0 <= int(self.pool.min()) <= int(self.pool.max()) < len(
                tokens):
            raise ValueError(f"commands must be a non-empty subset of 0..{len(tokens) - 1}")
        self._order, self._cursor = torch.empty(0, dtype=torch.int64), 0
        self._decoded: dict[tuple[int, ...], Formula | None] = {}
        self._make_specs(int(self.tokens.max()) + 1)
        self.set_seed(seed if seed is not None else int(torch.randint(1 << 30, ()).item()))

    @property
    def num_commands(self) -> int:
        return self.tokens.shape[0]

    def _make_specs(self, words: int) -> None:
        B, d, i64 = self.batch_size, self.device, torch.int64
        T, C, L = self.tokens.shape[1], self.num_commands, self.max_len + 1
        command = Bounded(0, C - 1, shape=B, dtype=i64, device=d)
        self.full_observation_spec = Composite(
            tokens=Bounded(0, max(words - 1, 1), shape=(*B, T), dtype=i64, device=d),
            length=Bounded(1, T, shape=B, dtype=i64, device=d),
            command=command,
            accepted=Binary(n=1, shape=(*B, 1), dtype=torch.bool, device=d),
            shape=B, device=d,
        )
        self.state_spec = Composite(command=command.clone(), shape=B, device=d)
        self.action_spec = Categorical(len(self.vocab), shape=(*B, L), dtype=i64, device=d)
        self.reward_spec = Unbounded(shape=(*B, 1), dtype=torch.float32, device=d)
        done = Categorical(2, shape=(*B, 1), dtype=torch.bool, device=d)
        self.full_done_spec = Composite(done=done, terminated=done.clone(),
                                        truncated=done.clone(), shape=B, device=d)

    # ---- commands ---------------------------------------------------------------------
    def draw_commands(self, n: int) -> torch.Tensor:
        """``[n]`` command indices of ``pool``: the next ones of the current pass (a new order
        each pass)."""
        self._before_draw = (self._order.clone(), self._cursor, self._generator.get_state())
        out = []
        while len(out) < n:
            if self._cursor >= len(self._order):
                C = len(self.pool)
                self._order = self.pool[torch.randperm(C, generator=self._generator)
                                        if self.shuffle else torch.arange(C)]
                self._cursor = 0
            take = self._order[self._cursor: self._cursor + n - len(out)]
            self._cursor += len(take)
            out.extend(take.tolist())
        return torch.tensor(out, dtype=torch.int64)

    def formulas(self, action: torch.Tensor) -> list[Formula | None]:
        """The formulas of ``action [..., L+1]`` (``None`` where the ids are no valid formula
        within the budget), flattened over the batch."""
        out = []
        for row in action.reshape(-1, action.shape[-1]).tolist():
            key = tuple(row)
            if key not in self._decoded:
                try:
                    f = self.vocab.decode(row)
                    f = f if f.size <= self.max_len else None
                except LTLSyntaxError:
                    f = None
                self._decoded[key] = f
            out.append(self._decoded[key])
        return out

    # ---- EnvBase API ------------------------------------------------------------------
    def _observe(self, command: torch.Tensor, batch: torch.Size) -> TensorDict:
        flat = command.reshape(-1)
        return TensorDict._new_unsafe({
            "tokens": self.tokens[flat].reshape(*batch, -1),
            "length": self.lengths[flat].reshape(batch),
            "command": command.reshape(batch),
        }, batch_size=batch, device=self.device)

    def _reset(self, tensordict: TensorDictBase | None = None, **kwargs) -> TensorDictBase:
        batch = tensordict.batch_size if tensordict is not None else self.batch_size
        given = None if tensordict is None else tensordict.get("command", None)
        reset = None if tensordict is None else tensordict.get("_reset", None)
        groups = batch[0] if len(batch) else 1
        if given is not None and reset is None:
            command = given.reshape(batch).to(torch.int64)
        else:
            fresh = self.draw_commands(groups).reshape(groups, *([1] * max(len(batch) - 1, 0)))
            command = fresh.expand(groups, *batch[1:]).reshape(batch).contiguous()
            if reset is not None and given is not None:  # keep rows that are not reset
                command = torch.where(reset.reshape(batch), command, given.reshape(batch))
        out = self._observe(command, batch)
        false = torch.zeros(*batch, 1, dtype=torch.bool, device=self.device)
        out.update({"accepted": false, "done": false, "terminated": false.clone(),
                    "truncated": false.clone()})
        return out

    def _step(self, tensordict: TensorDictBase) -> TensorDictBase:
        batch = tensordict.batch_size
        command = tensordict.get("command")
        formulas = self.formulas(tensordict.get("action"))
        commands = command.reshape(-1).tolist()
        reward = torch.as_tensor(self.rewards(commands, formulas), dtype=torch.float32)
        accepted = [f is not None and self._accepted(c, f)
                    for c, f in zip(commands, formulas, strict=True)]
        out = self._observe(command, batch)
        true = torch.ones(*batch, 1, dtype=torch.bool, device=self.device)
        out.update({
            "reward": reward.reshape(*batch, 1).to(self.device),
            "accepted": torch.tensor(accepted, dtype=torch.bool).reshape(*batch, 1),
            "done": true, "terminated": true.clone(), "truncated": ~true,
        })
        return out

    def _accepted(self, command: int, formula: Formula) -> bool:
        check = getattr(self.rewards, "accepted", None)
        return bool(check(command, formula)) if check is not None else False

    def _set_seed(self, seed: int | None) -> None:
        self._generator = torch.Generator()
        self._generator.manual_seed(int(seed) if seed is not None else 0)
        self._order, self._cursor = torch.empty(0, dtype=torch.int64), 0
        self._before_draw = (self._order, 0, self._generator.get_state())

    def state_dict(self) -> dict:
        """Where the command stream stood before its latest draw — the batch a collector holds
        ready — so that a resumed run loads it, resets its collector and draws that batch
        again (``train.parser.weak``)."""
        order, cursor, generator = self._before_draw
        return {"order": order.clone(), "cursor": cursor, "generator": generator.clone()}

    def load_state_dict(self, state: dict) -> None:
        self._order, self._cursor = state["order"].clone(), int(state["cursor"])
        self._generator.set_state(state["generator"])
        self._before_draw = (self._order.clone(), self._cursor, self._generator.get_state())

    def rand_action(self, tensordict: TensorDictBase | None = None) -> TensorDictBase:
        """Uniformly drawn *valid* formulas (a valid token uniformly at every step)."""
        if tensordict is None:
            tensordict = TensorDict(batch_size=self.batch_size, device=self.device)
        batch = tensordict.batch_size
        ids = random_formulas(self.mask, max(batch.numel(), 1), self._generator)
        tensordict.set("action", ids[: batch.numel()].reshape(*batch, -1).to(self.device))
        return tensordict


def worker_parse_env(seed: int, tokens: Sequence[Sequence[int]], rewards: FormulaRewards | Scorer,
                     **kwargs) -> ParseEnv:
    """A collector worker's :class:`ParseEnv`, built in the worker process from the picklable
    ``functools.partial(worker_parse_env, ...)``; ``seed`` also seeds the worker's torch RNG,
    which the policy samples from."""
    torch.manual_seed(seed)
    return ParseEnv(tokens, rewards, seed=seed, **kwargs)
