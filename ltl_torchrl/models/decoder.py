"""One attention decoder for the parser (formula tokens) and the generator (sentence words).

A stacked LSTM with Bahdanau (additive) attention over the encoder states, as in Bastings'
*Annotated Encoder-Decoder* (the implementation the paper cites): at step ``i`` the previous
top-layer state ``s_{i-1}`` queries the encoder states ``h`` for a context ``c_i``;
``[emb(y_{i-1}); c_i]`` feeds the LSTM, and
``p(y_i | y_<i, x) = softmax(W_o · dropout([emb(y_{i-1}); s_i; c_i]))``, restricted to the
tokens a *constraint* allows (``envs.formula_mask``: :class:`FormulaMask` for post-order
formulas, :class:`FreeMask` for words). The two decoders differ only in vocabulary and
constraint.

Decoding, batched over rows (sentences, or sentences × K samples):

- :meth:`AttnDecoder.sample` — ancestral sampling with ε-dithering (with probability ε a
  valid token uniformly, docs/spec.md §5.2), or ``greedy=True``;
- :meth:`AttnDecoder.beam_search` — masked beam search (width 10 by default), optionally
  rescored by GNMT's length and coverage penalties;
- :meth:`AttnDecoder.log_probs` — teacher-forced masked log-probabilities of given sequences.
"""

from __future__ import annotations

from typing import NamedTuple

import torch
from torch import Tensor, nn

from ltl_torchrl.ltl.tokens import BOS, PAD
from ltl_torchrl.models.encoder import Encoded


def masked_log_softmax(logits: Tensor, allowed: Tensor) -> Tensor:
    """``log_softmax`` over the allowed tokens; ``-inf`` elsewhere (rows need one allowed)."""
    return logits.masked_fill(~allowed, float("-inf")).log_softmax(-1)


class Context(NamedTuple):
    """Encoder states prepared for attention, and the decoder's start state."""

    memory: Tensor  # [N, T, M]
    keys: Tensor  # [N, T, A] projected memory
    mask: Tensor  # [N, T] bool
    h: Tensor  # [layers, N, H]
    c: Tensor  # [layers, N, H]

    def rows(self, idx: Tensor) -> Context:
        return Context(self.memory[idx], self.keys[idx], self.mask[idx], self.h[:, idx],
                       self.c[:, idx])

    def repeat(self, k: int) -> Context:
        if k == 1:
            return self
        return self.rows(torch.arange(self.memory.shape[0], device=self.memory.device)
                         .repeat_interleave(k))


class Decoded(NamedTuple):
    tokens: Tensor  # [N, S] int64, EOS then PAD
    log_prob: Tensor  # [N] sum of the model's masked log-probabilities of the tokens


class AttnDecoder(nn.Module):
    """Stacked LSTM + Bahdanau attention over ``Encoded`` states (module docstring).

    Args:
        vocab_size: output tokens (PAD=0, BOS=1, EOS=2 as in both vocabularies).
        memory_dim: size of the encoder states.
        emb_dim, hidden, layers, attn_dim: sizes; ``dropout`` before the output layer (0.2).
    """

    def __init__(self, vocab_size: int, memory_dim: int, emb_dim: int = 32, hidden: int = 256,
                 layers: int = 2, dropout: float = 0.2, attn_dim: int | None = None):
        super().__init__()
        attn_dim = attn_dim or hidden
        self.vocab_size, self.layers = vocab_size, layers
        self.embed = nn.Embedding(vocab_size, emb_dim, padding_idx=PAD)
        self.bridge = nn.Linear(memory_dim, hidden)
        self.key = nn.Linear(memory_dim, attn_dim, bias=False)
        self.query = nn.Linear(hidden, attn_dim, bias=False)
        self.energy = nn.Linear(attn_dim, 1, bias=False)
        self.rnn = nn.LSTM(emb_dim + memory_dim, hidden, layers, batch_first=True,
                           dropout=dropout if layers > 1 else 0.0)
        self.drop = nn.Dropout(dropout)
        self.out = nn.Linear(emb_dim + hidden + memory_dim, vocab_size)

    # ---- one step ---------------------------------------------------------------------
    def context(self, enc: Encoded) -> Context:
        final = enc.final
        if final.shape[0] != self.layers:  # encoder depth differs: start every layer from the top
            final = final[-1:].expand(self.layers, *final.shape[1:])
        h = torch.tanh(self.bridge(final))  # [layers, N, H]
        return Context(enc.memory, self.key(enc.memory), enc.mask, h, torch.zeros_like(h))

    def step(self, prev: Tensor, h: Tensor, c: Tensor, ctx: Context
             ) -> tuple[Tensor, Tensor, Tensor, Tensor]:
        """``prev [N]`` ids -> ``(logits [N, V], h, c, attention [N, T])``."""
        emb = self.embed(prev)  # [N, E]
        energy = self.energy(torch.tanh(self.query(h[-1])[:, None] + ctx.keys)).squeeze(-1)
        alpha = energy.masked_fill(~ctx.mask, float("-inf")).softmax(-1)  # [N, T]
        context = torch.bmm(alpha[:, None], ctx.memory)[:, 0]  # [N, M]
        out, (h, c) = self.rnn(torch.cat([emb, context], -1)[:, None], (h, c))
        logits = self.out(self.drop(torch.cat([emb, out[:, 0], context], -1)))
        return logits, h, c, alpha

    # ---- teacher forcing --------------------------------------------------------------
    def forward(self, enc: Encoded | Context, targets: Tensor) -> Tensor:
        """Logits ``[N, L, V]`` for ``targets [N, L]`` (inputs: BOS then the targets)."""
        ctx = enc if isinstance(enc, Context) else self.context(enc)
        h, c = ctx.h, ctx.c
        prev = torch.full_like(targets[:, 0], BOS)
        logits = []
        for t in range(targets.shape[1]):
            step_logits, h, c, _ = self.step(prev, h, c, ctx)
            logits.append(step_logits)
            prev = targets[:, t]
        return torch.stack(logits, 1)

    def log_probs(self, enc: Encoded | Context, targets: Tensor, constraint) -> Tensor:
        """``[N, L]`` masked log-probabilities of ``targets`` (0 after EOS; ``-inf`` where a
        target token is not allowed)."""
        logp = masked_log_softmax(self(enc, targets), constraint.sequence_masks(targets))
        return logp.gather(-1, targets[..., None])[..., 0]

    # ---- decoding ---------------------------------------------------------------------
    def sample(self, enc: Encoded | Context, constraint, k: int = 1, *, epsilon: float = 0.0,
               greedy: bool = False, generator: torch.Generator | None = None) -> Decoded:
        """``k`` sequences per row (rows ``[N] -> [N * k]``, each row's samples adjacent).

        ``epsilon``: per step, with that probability the token is drawn uniformly among the
        allowed ones instead of from the model; ``log_prob`` is always the model's.
        """
        ctx = (enc if isinstance(enc, Context) else self.context(enc)).repeat(k)
        n, dev = ctx.memory.shape[0], ctx.memory.device
        state, h, c = constraint.start(n, dev), ctx.h, ctx.c
        prev = torch.full((n,), BOS, dtype=torch.int64, device=dev)
        total = torch.zeros(n, device=dev)
        out = torch.full((n, constraint.max_steps), PAD, dtype=torch.int64, device=dev)
        for s in range(constraint.max_steps):
            logits, h, c, _ = self.step(prev, h, c, ctx)
            allowed = constraint.allowed(state)
            logp = masked_log_softmax(logits, allowed)
            if greedy:
                tok = logp.argmax(-1)
            else:
                tok = torch.multinomial(logp.exp(), 1, generator=generator)[:, 0]
                if epsilon > 0:
                    coin = torch.rand(n, generator=generator, device=dev) < epsilon
                    uniform = torch.multinomial(allowed.float(), 1, generator=generator)[:, 0]
                    tok = torch.where(coin, uniform, tok)
            total = total + logp.gather(1, tok[:, None])[:, 0]
            out[:, s] = tok
            state = constraint.advance(state, tok)
            prev = tok
            if bool(state.done.all()):
                break
        return Decoded(out, total)

    def beam_search(self, enc: Encoded | Context, constraint, width: int = 10,
                    length_penalty: float = 0.0, coverage: float = 0.0
                    ) -> tuple[Tensor, Tensor]:
        """``(tokens [N, W, S], scores [N, W])``, best first; ``scores`` are sums of masked
        log-probabilities (``-inf`` for slots no valid hypothesis filled).

        GNMT's rescoring of the final beam (Wu et al. 2016) when ``length_penalty`` α or
        ``coverage`` β is set: ``score / ((5 + |y|) / 6) ** α + β Σ_j log min(1, a_j)``, with
        ``|y|`` the tokens up to EOS and ``a_j`` the attention word ``j`` received over them;
        longer parses, and parses that attend to every word, rank higher.
        """
        ctx = (enc if isinstance(enc, Context) else self.context(enc)).repeat(width)
        n, dev, V = ctx.memory.shape[0], ctx.memory.device, self.vocab_size
        N = n // width
        scores = torch.full((N, width), float("-inf"), device=dev)
        scores[:, 0] = 0.0
        state, h, c = constraint.start(n, dev), ctx.h, ctx.c
        prev = torch.full((n,), BOS, dtype=torch.int64, device=dev)
        hist = torch.full((n, constraint.max_steps), PAD, dtype=torch.int64, device=dev)
        # [n, T] attention each word received so far (only for the coverage penalty)
        cover = torch.zeros(ctx.mask.shape, device=dev) if coverage else None
        base = torch.arange(N, device=dev)[:, None] * width
        for s in range(constraint.max_steps):
            logits, h, c, attn = self.step(prev, h, c, ctx)
            alive = torch.isfinite(scores).reshape(n, 1)
            if cover is not None:
                cover = cover + attn * (alive & ~state.done[:, None])
            allowed = torch.where(alive, constraint.allowed(state), constraint.pad_only)
            cand = scores.reshape(n, 1) + masked_log_softmax(logits, allowed)  # [n, V]
            scores, idx = cand.reshape(N, width * V).topk(width, -1)  # [N, W]
            rows = (base + idx // V).reshape(n)
            tok = (idx % V).reshape(n)
            h, c, state, hist = h[:, rows], c[:, rows], state.index(rows), hist[rows]
            cover = None if cover is None else cover[rows]
            hist[:, s] = tok
            state = constraint.advance(state, tok)
            prev = tok
            if bool((state.done | ~torch.isfinite(scores).reshape(n)).all()):
                break
        hist = hist.reshape(N, width, -1)
        if length_penalty or coverage:
            lp = ((5.0 + (hist != PAD).sum(-1)) / 6.0) ** length_penalty
            cp = 0.0 if cover is None else coverage * (
                cover.clamp(1e-6, 1.0).log().masked_fill(~ctx.mask, 0.0).sum(-1).reshape(N, width))
            scores, order = (scores / lp + cp).sort(-1, True)
            hist = hist.gather(1, order[..., None].expand_as(hist))
        return hist, scores
