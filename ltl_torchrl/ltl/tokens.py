"""Post-order token vocabulary for the parser decoder, and the validity mask used while decoding.

Ids: ``PAD=0, BOS=1, EOS=2``, then the atoms (in the given order), the enabled unary operators
(``G F [X] [!]``), then ``U & |``.  Because every operator has a fixed arity, whether a prefix can
still be completed depends only on the operand-stack depth ``d`` and the number ``r`` of formula
tokens still allowed (``max_len`` counts formula tokens, not BOS/EOS):

- atom: ``d + 1 <= max_depth`` and ``r >= d + 1`` (then ``d`` binary operators reduce the stack);
- unary: ``d >= 1`` and ``r >= d``;   binary: ``d >= 2`` and ``r >= d - 1``;   EOS: ``d == 1``.

A decoder tracks ``d`` with ``depth += depth_delta[token]`` and gathers
``mask_table(L)[d, L_cur - t]``; one table built for the largest budget serves every smaller one.
After EOS, callers emit PAD (never valid in the mask).
"""

from __future__ import annotations

from collections.abc import Iterable, Sequence
from functools import lru_cache

import numpy as np

from .formula import Formula
from .parser import from_rpn
from .symbols import BASE_ATOMS, PAPER, Formalism

SPECIALS = ("<pad>", "<bos>", "<eos>")
PAD, BOS, EOS = 0, 1, 2


class Vocabulary:
    """Token ids for post-order formulas over ``atoms`` with the operators ``formalism`` enables.

    >>> from ltl_torchrl.ltl import parse
    >>> vocab = Vocabulary()
    >>> vocab.tokens[:4], len(vocab)
    (('<pad>', '<bos>', '<eos>', 'apple'), 14)
    >>> ids = vocab.encode(parse("G (apple | tree) & F flag"))
    >>> str(vocab.decode(ids))
    'G (apple | tree) & F flag'
    """

    PAD, BOS, EOS = PAD, BOS, EOS

    def __init__(self, atoms: Sequence[str] = BASE_ATOMS, formalism: Formalism = PAPER):
        self.atoms = tuple(atoms)
        self.formalism = formalism
        self.unary = formalism.unary
        self.binary = formalism.binary
        self.tokens = SPECIALS + self.atoms + self.unary + self.binary
        if len(set(self.tokens)) != len(self.tokens):
            raise ValueError(f"duplicate tokens in vocabulary {self.tokens}")
        self.index = {t: i for i, t in enumerate(self.tokens)}
        n_a, n_u, n_b = len(self.atoms), len(self.unary), len(self.binary)
        kinds = [0] * len(SPECIALS) + [1] * n_a + [2] * n_u + [3] * n_b
        self.kind = np.array(kinds, dtype=np.int64)  # [V] 0 special, 1 atom, 2 unary, 3 binary
        self.is_atom = self.kind == 1
        self.is_unary = self.kind == 2
        self.is_binary = self.kind == 3
        self.is_eos = np.arange(len(self.tokens)) == EOS
        delta = {0: 0, 1: 1, 2: 0, 3: -1}  # operand-stack change: atom +1, binary -1
        self.depth_delta = np.array([delta[k] for k in kinds], dtype=np.int64)  # [V]

    def __len__(self) -> int:
        return len(self.tokens)

    def __repr__(self) -> str:
        return f"Vocabulary(atoms={self.atoms}, formalism={self.formalism})"

    # ---- encode / decode -------------------------------------------------------------
    def encode(self, f: Formula, eos: bool = True) -> list[int]:
        """Post-order ids of ``f`` (plus EOS); ``ValueError`` for tokens outside the vocabulary."""
        try:
            ids = [self.index[t] for t in f.rpn()]
        except KeyError as e:
            raise ValueError(f"token {e.args[0]!r} of {str(f)!r} is not in {self!r}") from None
        return ids + [EOS] if eos else ids

    def encode_batch(self, formulas: Sequence[Formula], length: int | None = None) -> np.ndarray:
        """``[N, length]`` int64 ids with EOS then PAD; ``length`` defaults to the longest + 1."""
        rows = [self.encode(f) for f in formulas]
        length = max(map(len, rows), default=1) if length is None else length
        out = np.full((len(rows), length), PAD, dtype=np.int64)
        for i, r in enumerate(rows):
            if len(r) > length:
                raise ValueError(f"formula {i} needs {len(r)} ids, length is {length}")
            out[i, : len(r)] = r
        return out

    def decode(self, ids: Iterable[int]) -> Formula:
        """The formula of ``ids`` (a leading BOS is skipped; EOS or PAD ends it).

        Raises ``LTLSyntaxError`` if the tokens do not form exactly one formula.
        """
        toks: list[str] = []
        for n, i in enumerate(ids):
            i = int(i)
            if i == BOS and n == 0:
                continue
            if i in (EOS, PAD):
                break
            if not 0 <= i < len(self.tokens) or i < len(SPECIALS):
                toks.append(f"<id {i}>")
            else:
                toks.append(self.tokens[i])
        return from_rpn(toks, atoms=None)  # the vocabulary already fixed the atoms

    def prefix_depth(self, ids: Iterable[int]) -> int:
        """Operand-stack depth after the formula tokens of ``ids`` (BOS/PAD ignored)."""
        return int(sum(self.depth_delta[int(i)] for i in ids))

    # ---- validity mask ---------------------------------------------------------------
    def _mask(self, d: np.ndarray, r: np.ndarray, max_depth: int | None) -> np.ndarray:
        """``[..., V]`` bool mask for depth ``d`` and remaining budget ``r`` (broadcast)."""
        d, r = np.asarray(d)[..., None], np.asarray(r)[..., None]
        atom = (r >= d + 1) if max_depth is None else (r >= d + 1) & (d + 1 <= max_depth)
        return (
            (self.is_atom & atom)
            | (self.is_unary & (d >= 1) & (r >= d))
            | (self.is_binary & (d >= 2) & (r >= d - 1))
            | (self.is_eos & (d == 1))
        )

    def valid_next(
        self, prefix_or_depth: int | Iterable[int], remaining: int, max_depth: int | None = None
    ) -> np.ndarray:
        """``[V]`` bool: tokens that keep the prefix completable within ``remaining`` more
        formula tokens.  Pass the stack depth, or the prefix ids to compute it."""
        depth = prefix_or_depth
        if not isinstance(depth, (int, np.integer)):
            depth = self.prefix_depth(depth)
        return self._mask(np.int64(depth), np.int64(remaining), max_depth)

    def valid_next_batch(self, depth, remaining, max_depth: int | None = None) -> np.ndarray:
        """``[B, V]`` bool for arrays ``depth [B]``, ``remaining [B]``."""
        return self._mask(np.asarray(depth), np.asarray(remaining), max_depth)

    def mask_table(self, max_len: int, max_depth: int | None = None) -> np.ndarray:
        """``[D + 1, max_len + 1, V]`` bool, ``table[d, r] = valid_next(d, r)``.

        ``D = max_depth`` or, without a cap, the deepest stack reachable in ``max_len`` tokens.
        """
        return _mask_table(self, max_len, max_depth)


@lru_cache(maxsize=64)
def _mask_table(vocab: Vocabulary, max_len: int, max_depth: int | None) -> np.ndarray:
    depth_cap = (max_len + 1) // 2 if max_depth is None else max_depth
    d = np.arange(depth_cap + 1)[:, None]
    r = np.arange(max_len + 1)[None, :]
    table = vocab._mask(d, r, max_depth)
    table.flags.writeable = False
    return table
