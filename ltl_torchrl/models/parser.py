"""The parser (docs/spec.md §5): one encoder, a masked formula decoder and a sentence generator.

``Parser`` holds a :class:`~.vocab.WordVocab`, an :class:`~.encoder.Encoder` (embeddings,
GloVe-initialised when available, into a 2-layer BiLSTM) and two :class:`~.decoder.AttnDecoder`
s: ``decoder`` over post-order formula tokens under a :class:`FormulaMask` (every decoded
sequence is a formula within the length budget), ``generator`` over words under a
:class:`FreeMask` (reconstruction, ``J_GEN``).

``ParserConfig.embeddings="frozen"`` keeps the GloVe vectors fixed, so a word never seen in
training still has a meaning: at parse time it gets its GloVe row (appended in memory, read
from the installed package), or the row of its nearest spelling (:meth:`Glove.nearest`);
only words with neither are UNK. The generator's vocabulary stays the training words.
``embeddings="minilm"`` reads every word, in its sentence, with a frozen MiniLM sentence
encoder instead (:mod:`~.minilm`; the rows of each new sentence are appended the same way).

For TorchRL, :func:`~.parser_actor.make_parser_actor` wraps it as a ``ProbabilisticActor``
whose action is the whole token sequence (``envs.parse_env.ParseEnv``).

>>> p = Parser(WordVocab.build(["get the apple"]), ParserConfig(glove=False))
>>> [f] = p.parse(["get the apple"], mode="greedy", max_len=5)
>>> f.size <= 5
True
"""

from __future__ import annotations

import dataclasses
import math
from collections.abc import Sequence
from pathlib import Path

import torch
from torch import Tensor, nn

from ltl_torchrl.data.grammar import tokenize
from ltl_torchrl.data.product import TransitionCache
from ltl_torchrl.envs.formula_mask import FormulaMask, FreeMask
from ltl_torchrl.ltl import PAD, Formalism, Formula, Vocabulary
from ltl_torchrl.models.decoder import AttnDecoder, Decoded
from ltl_torchrl.models.encoder import Encoded, Encoder
from ltl_torchrl.models.glove import DIM, NAME, GloveMissing, load_glove
from ltl_torchrl.models.mbr import MBR, mbr_first
from ltl_torchrl.models.minilm import DIM as MINILM_DIM
from ltl_torchrl.models.minilm import NAME as MINILM
from ltl_torchrl.models.minilm import MiniLMMissing, load_minilm
from ltl_torchrl.models.vocab import (
    SPECIALS,
    UNK,
    WordModelCheckpoint,
    WordVocab,
    init_glove,
    pad,
)
from ltl_torchrl.runtime import verify_checksum

KIND = "parser"


@dataclasses.dataclass
class ParserConfig:
    """Architecture and decoding defaults (sized for 2 CPU cores; the paper used 1000 units)."""

    emb_dim: int = 50  # word embeddings (50: GloVe 6B-50d)
    enc_hidden: int = 128  # per direction
    dec_hidden: int = 256
    dec_emb: int = 32  # formula-token / generator-word input embeddings
    attn_dim: int = 128
    layers: int = 2
    dropout: float = 0.2
    max_len: int = 20  # formula length budget (tokens); curricula pass their own
    max_words: int = 100  # longer sentences are cut (a 500-word input still parses)
    generator: bool = True
    glove: bool = True  # use GloVe when the optional extra is installed
    embeddings: str = "frozen"  # with glove: frozen (the glove.6B.50d vectors of any word,
    #   never trained: words unseen in training keep their meaning; needs emb_dim=50) |
    #   finetune (GloVe initialises the training words' rows, then trains them) |
    #   minilm (frozen contextual vectors of a MiniLM sentence encoder; needs emb_dim=384)
    negation: bool = False  # formalism switches (docs/spec.md §1.9)
    next: bool = False

    def __post_init__(self):
        if self.embeddings not in ("finetune", "frozen", "minilm"):
            raise ValueError(f"model.embeddings must be finetune, frozen or minilm, got "
                             f"{self.embeddings!r}")
        if not self.glove and self.embeddings == "frozen":  # no vectors to freeze: they train
            self.embeddings = "finetune"
        if self.embeddings == "frozen" and self.emb_dim != DIM:
            raise ValueError(f"model.embeddings=frozen reads the 50-d GloVe vectors: "
                             f"model.emb_dim must be 50, got {self.emb_dim}")
        if self.embeddings == "minilm" and self.emb_dim != MINILM_DIM:
            raise ValueError(f"model.embeddings=minilm reads {MINILM_DIM}-d vectors: "
                             f"model.emb_dim must be {MINILM_DIM}, got {self.emb_dim}")


def _required(load, missing: type[ImportError], what: str):
    """``load()``, its ``missing`` extra re-raised with what this parser reads."""
    try:
        return load()
    except missing as err:
        raise missing(f"{err}: this parser reads frozen {what}") from None


class Parser(WordModelCheckpoint, nn.Module):
    """Encoder + formula decoder (+ generator). See the module docstring."""

    KIND = KIND
    CONFIG = ParserConfig

    def __init__(self, words: WordVocab, config: ParserConfig | None = None):
        super().__init__()
        self.config = cfg = config or ParserConfig()
        self.words = words
        self.formulas = Vocabulary(formalism=Formalism(negation=cfg.negation, next=cfg.next))
        self.encoder = Encoder(len(words), cfg.emb_dim, cfg.enc_hidden, cfg.layers, cfg.dropout)
        m = self.encoder.output_dim
        sizes = dict(emb_dim=cfg.dec_emb, hidden=cfg.dec_hidden, layers=cfg.layers,
                     dropout=cfg.dropout, attn_dim=cfg.attn_dim)
        self.decoder = AttnDecoder(len(self.formulas), m, **sizes)
        self.generator = AttnDecoder(len(words), m, **sizes) if cfg.generator else None
        self._masks: dict[tuple, FormulaMask] = {}
        self.frozen = cfg.embeddings == "frozen" and cfg.glove
        self._meanings: dict[str, str | None] = {}  # frozen: word -> the word it is read as
        self._rows: dict[str, int] = {}  # frozen: GloVe word -> its id in encoder.extra
        self.atom_names: dict[str, str] = {}  # word -> the atom it names (:meth:`named_first`)
        self.contextual = cfg.embeddings == "minilm"
        self._sentences: dict[tuple[str, ...], list[int]] = {}  # minilm: words -> their ids
        if self.contextual:
            self._minilm = _required(load_minilm, MiniLMMissing,
                                     f"{MINILM} vectors (model.embeddings=minilm)")
        if self.frozen:
            self._glove = _required(load_glove, GloveMissing, f"{NAME} vectors "
                                    "(model.embeddings=frozen; finetune works without)")
            self._message = init_glove(self.encoder.embed, words)
        if self.frozen or self.contextual:
            self.encoder.embed.weight.requires_grad_(False)

    def init_embeddings(self) -> str:
        """GloVe rows for the known words when enabled and installed; returns a log line."""
        if self.frozen:
            return f"{self._message}, frozen; unseen words read from {NAME} when parsing"
        if self.contextual:
            return f"{MINILM}: every word read in its sentence by the frozen encoder"
        return init_glove(self.encoder.embed, self.words, self.config.glove)

    def payload(self, **extra):
        """:meth:`WordModelCheckpoint.payload`, naming the frozen vectors (``"vectors"``)."""
        mine = {"vectors": NAME} if self.frozen else {"vectors": MINILM} if self.contextual else {}
        if self.atom_names:
            mine["atom_names"] = dict(self.atom_names)
        return super().payload(**mine, **extra)

    @classmethod
    def from_payload(cls, payload):
        """As :meth:`WordModelCheckpoint.from_payload`; checkpoints older than the
        ``embeddings`` setting fine-tuned theirs."""
        if payload.get("vectors", NAME) not in (NAME, MINILM):
            raise ValueError(f"this parser reads {payload['vectors']} vectors; only {NAME} "
                             f"and {MINILM} are supported")
        config = {"embeddings": "finetune", **payload.get("config", {})}
        model = super().from_payload({**payload, "config": config})
        model.atom_names = dict(payload.get("atom_names", {}))
        return model

    @property
    def device(self) -> torch.device:
        return self.encoder.embed.weight.device

    # ---- encoding ---------------------------------------------------------------------
    def meaning(self, word: str) -> str | None:
        """The word whose vector ``word`` is read with: itself when a training word (frozen:
        any GloVe word), else (frozen) its nearest spelling; ``None``: no meaning (UNK)."""
        if word in self.words.index or self.contextual:
            return word
        if not self.frozen:
            return None
        if word not in self._meanings:
            self._meanings[word] = word if word in self._glove.index else self._glove.nearest(
                word, self.words.tokens[len(SPECIALS):])
        return self._meanings[word]

    def unknown(self, sentence: str) -> list[str]:
        """The words of ``sentence`` without a meaning (read as UNK)."""
        return [w for w in tokenize(sentence) if self.meaning(w) is None]

    def word_id(self, word: str) -> int:
        """The encoder id of ``word``; frozen, a new GloVe word's row is appended first."""
        m = self.meaning(word)
        if m is None:
            return UNK
        if m in self.words.index:
            return self.words.index[m]
        if m not in self._rows:
            self._rows[m] = self.encoder.extend(self._glove.vector(m)[None])
        return self._rows[m]

    def sentence_ids(self, sentences: Sequence[str]) -> list[list[int]]:
        """minilm: the encoder ids of each sentence's words, its MiniLM rows appended once."""
        words = [tuple(tokenize(s)[: self.config.max_words]) for s in sentences]
        new = [w for w in dict.fromkeys(words) if w not in self._sentences]
        if new:
            vectors = self._minilm.word_vectors(new)
            first = self.encoder.extend(torch.cat(vectors))
            for w, v in zip(new, vectors, strict=True):
                self._sentences[w] = list(range(first, first + len(v)))
                first += len(v)
        return [self._sentences[w] for w in words]

    def tokenize(self, sentences: Sequence[str]) -> tuple[Tensor, Tensor]:
        """``(tokens [N, T], lengths [N])`` on the parser's device (word ids then EOS)."""
        if self.contextual:
            tokens, lengths = pad([ids + [WordVocab.EOS] for ids in self.sentence_ids(sentences)])
        elif self.frozen:
            tokens, lengths = pad([[self.word_id(w) for w in tokenize(s)[: self.config.max_words]]
                                   + [WordVocab.EOS] for s in sentences])
        else:
            tokens, lengths = self.words.encode_batch(sentences, self.config.max_words)
        return tokens.to(self.device), lengths.to(self.device)

    def encode(self, tokens: Tensor, lengths: Tensor) -> Encoded:
        return self.encoder(tokens, lengths)

    def mask(self, max_len: int | None = None) -> FormulaMask:
        """The (cached) formula constraint for a length budget (default ``config.max_len``)."""
        key = (int(max_len or self.config.max_len), self.device)
        if key not in self._masks:
            self._masks[key] = FormulaMask(self.formulas, key[0], device=self.device)
        return self._masks[key]

    # ---- likelihoods ------------------------------------------------------------------
    def formula_log_prob(self, enc: Encoded, targets: Tensor, max_len: int | None = None
                         ) -> Tensor:
        """``[N]`` ``log p(z | x)`` of ``targets [N, L]`` (formula ids, EOS then PAD)."""
        return self.decoder.log_probs(enc, targets, self.mask(max_len)).sum(-1)

    @torch.no_grad()
    def score(self, enc: Encoded, rows: Tensor, targets: Tensor, chunk: int = 4096) -> Tensor:
        """``[N]`` ``log p(z | x)`` of ``targets [N, L]`` for sentences ``rows [N]`` of ``enc``,
        ``chunk`` at a time, sorted by formula then sentence length and each chunk cut after
        its longest of both: the sums are :meth:`formula_log_prob`'s (teacher forcing stops at
        EOS, attention ignores padding), at a fraction of the steps."""
        sizes, words = (targets != PAD).sum(-1), enc.mask.sum(-1)[rows]
        order = torch.argsort(sizes * (int(words.max()) + 1) + words)
        out = torch.empty(len(targets), device=targets.device)
        for i in range(0, len(order), chunk):
            idx = order[i: i + chunk]
            sub, t = enc.index(rows[idx]), int(words[idx].max())
            out[idx] = self.formula_log_prob(Encoded(sub.memory[:, :t], sub.mask[:, :t],
                                                     sub.final),
                                             targets[idx, : int(sizes[idx].max())])
        return out

    def sentence_nll(self, enc: Encoded, tokens: Tensor) -> Tensor:
        """``[N]`` generator reconstruction loss ``-log p(x | x)`` (``tokens`` end in EOS)."""
        if self.generator is None:
            raise ValueError("this parser has no generator (model.generator=false)")
        free = FreeMask(len(self.words), tokens.shape[1], device=tokens.device)
        tokens = tokens.masked_fill(tokens >= len(self.words), UNK)  # words met at parse time
        return -self.generator.log_probs(enc, tokens, free).sum(-1)

    # ---- decoding ---------------------------------------------------------------------
    def sample(self, enc: Encoded, k: int = 1, max_len: int | None = None,
               epsilon: float = 0.0, generator: torch.Generator | None = None) -> Decoded:
        """``k`` formulas per sentence: ``tokens [N * k, max_len + 1]`` (samples adjacent)."""
        return self.decoder.sample(enc, self.mask(max_len), k, epsilon=epsilon,
                                   generator=generator)

    def greedy(self, enc: Encoded, max_len: int | None = None) -> Decoded:
        return self.decoder.sample(enc, self.mask(max_len), greedy=True)

    def beam(self, enc: Encoded, max_len: int | None = None, width: int = 10,
             length_penalty: float = 0.0, coverage: float = 0.0) -> tuple[Tensor, Tensor]:
        """``(tokens [N, W, max_len + 1], scores [N, W])``, best first (the two penalties:
        :meth:`AttnDecoder.beam_search`)."""
        return self.decoder.beam_search(enc, self.mask(max_len), width, length_penalty,
                                        coverage)

    def named_first(self, sentences: Sequence[str], ids: Tensor, scores: Tensor
                    ) -> tuple[Tensor, Tensor]:
        """The beam ``(ids [N, W, L], scores [N, W])`` of ``sentences`` reordered so that the
        candidates that mention every atom the sentence names come first, each group in beam
        order (``atom_names``: word -> atom, learned by weak supervision from where the
        demonstrations go, docs/spec.md §5.6; a word is looked up by its :meth:`meaning`).
        Without names the beam is unchanged."""
        if not self.atom_names:
            return ids, scores
        order = []
        for sentence, row, row_scores in zip(sentences, ids.tolist(), scores.tolist(),
                                             strict=True):
            want = self.named_atoms(sentence)
            missing = [s == -math.inf or not want <= self.formulas.decode(t).atoms()
                       for t, s in zip(row, row_scores, strict=True)]
            order.append(sorted(range(len(row)), key=missing.__getitem__))
        index = torch.tensor(order, device=ids.device)
        return ids.gather(1, index[..., None].expand_as(ids)), scores.gather(1, index)

    def named_atoms(self, sentence: str) -> set[str]:
        """The atoms the sentence's words name (``atom_names``; empty without names)."""
        return {self.atom_names[m] for m in map(self.meaning, tokenize(sentence))
                if m in self.atom_names}

    @torch.no_grad()
    def nbest(self, sentences: Sequence[str], mode: str = "beam", width: int = 10,
              named: bool = True, batch_size: int = 256, mbr: MBR | None = None
              ) -> list[list[tuple[Formula, float]]]:
        """Each sentence's candidates ``(formula, log p(z | x))``, best first, in eval mode:
        the beam of ``width`` (``named``: :meth:`named_first`), the greedy parse, or (``mbr``)
        the named-first beam with the minimum-Bayes-risk choice among the candidates that name
        every named atom (all, if none does) moved to the front (:mod:`~.mbr`, settings
        ``mbr``)."""
        if mode == "mbr":
            cache = TransitionCache()
            out = []
            for sentence, row in zip(sentences, self.nbest(sentences, "beam", width, named,
                                                           batch_size), strict=True):
                want = self.named_atoms(sentence) if named else set()
                pool = sum(want <= f.atoms() for f, _ in row) or len(row)
                out.append(mbr_first(sentence, row, pool, mbr or MBR(), cache))
            return out
        was = self.training
        self.eval()
        out = []
        try:
            for i in range(0, len(sentences), batch_size):
                batch = list(sentences[i: i + batch_size])
                enc = self.encode(*self.tokenize(batch))
                if mode == "greedy":
                    dec = self.greedy(enc)
                    ids, scores = dec.tokens[:, None], dec.log_prob[:, None]
                elif mode == "beam":
                    ids, scores = self.beam(enc, width=width)
                    if named:
                        ids, scores = self.named_first(batch, ids, scores)
                else:
                    raise ValueError(f"unknown decoding mode {mode!r} (beam, greedy, mbr)")
                out += [[(self.formulas.decode(t), s) for t, s in zip(row, row_scores,
                                                                      strict=True)
                         if s > -math.inf] for row, row_scores in zip(ids.tolist(),
                                                                     scores.tolist(),
                                                                     strict=True)]
        finally:
            self.train(was)
        return out

    @torch.no_grad()
    def parse(self, sentences: Sequence[str], mode: str = "beam", width: int = 10,
              max_len: int | None = None, batch_size: int = 256, length_penalty: float = 0.0,
              coverage: float = 0.0, mbr: MBR | None = None) -> list[Formula]:
        """One formula per sentence (``mode``: ``beam``, ``greedy``, ``sample`` or ``mbr``, the
        first of :meth:`nbest`'s, with settings ``mbr``; the beam's ``length_penalty`` α and
        ``coverage`` β: :meth:`AttnDecoder.beam_search`, not used by ``mbr``). A single
        string is one sentence (a list of one formula); :class:`ltl_torchrl.Parser` adds the
        n-best and notes."""
        if isinstance(sentences, str):
            sentences = [sentences]
        if mode == "mbr":
            return [row[0][0] for row in self.nbest(sentences, "mbr", width,
                                                    batch_size=batch_size, mbr=mbr)]
        was = self.training
        self.eval()
        out: list[Formula] = []
        try:
            for i in range(0, len(sentences), batch_size):
                batch = sentences[i: i + batch_size]
                enc = self.encode(*self.tokenize(batch))
                if mode == "beam":
                    beam = self.beam(enc, max_len, width, length_penalty, coverage)
                    ids = self.named_first(batch, *beam)[0][:, 0]
                elif mode in ("greedy", "sample"):
                    dec = self.greedy(enc, max_len) if mode == "greedy" else self.sample(
                        enc, 1, max_len)
                    ids = dec.tokens
                else:
                    raise ValueError(f"unknown decoding mode {mode!r} (beam, greedy, sample, "
                                     "mbr)")
                out.extend(self.formulas.decode(row) for row in ids.tolist())
        finally:
            self.train(was)
        return out



def load_parser(path: str | Path, map_location: str | torch.device = "cpu") -> Parser:
    """A :class:`Parser` from a checkpoint file (``Parser.payload`` saved with torch.save or
    ``save_checkpoint``, whose checksum is verified: ``CheckpointError`` if corrupted)."""
    payload = verify_checksum(torch.load(path, map_location=map_location, weights_only=True), path)
    return Parser.from_payload(payload).eval()
