"""Masked decoding: every decoded sequence is one formula within the budget; masked
log-probabilities are a distribution over the valid tokens; the three decoders and teacher
forcing agree with each other."""

import copy

import pytest
import torch

from ltl_torchrl.envs.formula_mask import FormulaMask, FreeMask, random_formulas
from ltl_torchrl.ltl import Vocabulary, from_rpn, parse
from ltl_torchrl.ltl.tokens import BOS, EOS, PAD
from ltl_torchrl.models import Parser, ParserConfig, WordVocab
from ltl_torchrl.models.decoder import masked_log_softmax
from ltl_torchrl.models.encoder import Encoded

SENTENCES = ["always hold the apple", "eventually go to the flag and take the pear",
             "", "zzz qqq unknown words only", "the " * 200]
BUDGETS = (1, 2, 3, 4, 7, 12, 20)


@pytest.fixture(scope="module")
def parser():
    torch.manual_seed(0)
    p = Parser(WordVocab.build(SENTENCES[:2]),
               ParserConfig(glove=False, enc_hidden=16, dec_hidden=32, attn_dim=16, dec_emb=8))
    with torch.no_grad():  # a peaked, far-from-uniform model: decoding choices matter
        p.decoder.out.weight.mul_(8.0)
    return p.eval()


@pytest.fixture(scope="module")
def enc(parser):
    return parser.encode(*parser.tokenize(SENTENCES))


def check_rows(vocab, ids, budget):
    """Each row: formula tokens, one EOS, then only PAD; the formula parses within budget."""
    for row in ids.tolist():
        assert EOS in row
        end = row.index(EOS)
        assert all(t == PAD for t in row[end + 1:])
        toks = [vocab.tokens[t] for t in row[:end]]
        f = from_rpn(toks)  # raises if not exactly one formula
        assert 1 <= f.size <= budget
        assert vocab.decode(row) is f


@pytest.mark.parametrize("budget", BUDGETS)
def test_sampled_greedy_and_beam_formulas_parse_within_budget(parser, enc, budget):
    vocab = parser.formulas
    g = torch.Generator().manual_seed(budget)
    for eps in (0.0, 0.15, 1.0):
        dec = parser.sample(enc, k=16, max_len=budget, epsilon=eps, generator=g)
        assert dec.tokens.shape == (len(SENTENCES) * 16, budget + 1)
        check_rows(vocab, dec.tokens, budget)
    check_rows(vocab, parser.greedy(enc, budget).tokens, budget)
    tokens, scores = parser.beam(enc, budget, width=10)
    assert tokens.shape[:2] == (len(SENTENCES), 10)
    alive = torch.isfinite(scores)
    assert alive[:, 0].all()
    check_rows(vocab, tokens[alive], budget)
    assert (scores[:, :-1] >= scores[:, 1:]).all()  # best first


def test_random_formulas_parse_within_budget():
    vocab = Vocabulary()
    for budget in BUDGETS:
        ids = random_formulas(FormulaMask(vocab, budget), 200, torch.Generator().manual_seed(0))
        check_rows(vocab, ids, budget)


def test_masked_log_probs_are_a_distribution_over_valid_tokens(parser, enc):
    mask = parser.mask(7)
    vocab = parser.formulas
    target = torch.as_tensor(vocab.encode_batch([parse("G (apple | tree) & F flag")] * 5, 8))
    masks = mask.sequence_masks(target)  # [5, 8, V]
    logp = masked_log_softmax(parser.decoder(enc, target), masks)
    assert torch.allclose(logp.exp().sum(-1), torch.ones(5, 8), atol=1e-5)
    assert torch.isneginf(logp[~masks]).all() and torch.isfinite(logp[masks]).all()
    # the teacher-forced masks are the step-by-step ones, and agree with Vocabulary.valid_next
    state = mask.start(5)
    for t in range(8):
        assert torch.equal(mask.allowed(state), masks[:, t])
        if t < 7:
            r = 7 - t
            d = vocab.prefix_depth(target[0, :t].tolist())
            assert mask.allowed(state)[0].numpy().tolist() == vocab.valid_next(d, r).tolist()
        state = mask.advance(state, target[:, t])


def test_free_mask_forbids_pad_and_bos_and_forces_eos():
    m = FreeMask(10, max_len=3)
    state = m.start(2)
    allowed = m.allowed(state)
    assert not allowed[:, :2].any() and allowed[:, 2:].all()
    for _ in range(3):
        state = m.advance(state, torch.tensor([5, 6]))
    assert m.allowed(state).nonzero()[:, 1].tolist() == [EOS, EOS]


def test_sample_and_beam_log_probs_equal_teacher_forcing(parser, enc):
    g = torch.Generator().manual_seed(3)
    dec = parser.sample(enc, k=4, max_len=9, epsilon=0.15, generator=g)
    tf = parser.formula_log_prob(enc.repeat(4), dec.tokens, 9)
    assert torch.allclose(dec.log_prob, tf, atol=1e-4)
    tokens, scores = parser.beam(enc, 9, width=5)
    tf = parser.formula_log_prob(enc, tokens[:, 0], 9)
    assert torch.allclose(scores[:, 0], tf, atol=1e-4)


def test_score_in_sorted_trimmed_chunks_equals_teacher_forcing(parser, enc):
    g = torch.Generator().manual_seed(5)
    rows = torch.randint(len(SENTENCES), (40,), generator=g)
    dec = parser.sample(enc.index(rows), max_len=parser.config.max_len, generator=g)
    expected = parser.formula_log_prob(enc.index(rows), dec.tokens)
    assert len(set((dec.tokens != PAD).sum(-1).tolist())) > 3  # lengths differ: chunks trim
    assert torch.allclose(parser.score(enc, rows, dec.tokens, chunk=7), expected, atol=1e-4)


def test_beam_of_width_one_is_greedy_and_wider_beams_score_no_lower(parser, enc):
    greedy = parser.greedy(enc, 12)
    tokens, scores = parser.beam(enc, 12, width=1)
    assert torch.equal(tokens[:, 0], greedy.tokens)
    assert torch.allclose(scores[:, 0], greedy.log_prob, atol=1e-4)
    _, wide = parser.beam(enc, 12, width=10)
    assert (wide[:, 0] >= greedy.log_prob - 1e-4).all()


def test_k_samples_per_command_are_a_batch_dimension(parser, enc):
    dec = parser.sample(enc, k=128, max_len=12, generator=torch.Generator().manual_seed(0))
    rows = dec.tokens.view(len(SENTENCES), 128, -1)
    # row i's samples come from sentence i: their teacher-forced log-probs under sentence i
    lp = parser.formula_log_prob(enc.repeat(128), dec.tokens, 12).view(len(SENTENCES), 128)
    assert torch.allclose(lp, dec.log_prob.view(len(SENTENCES), 128), atol=1e-4)
    assert rows.shape == (len(SENTENCES), 128, 13)


def test_epsilon_one_draws_valid_tokens_uniformly():
    """With ε = 1 the first token is uniform over the 6 atoms, whatever the model says."""
    torch.manual_seed(0)
    p = Parser(WordVocab.build(["a"]), ParserConfig(glove=False, enc_hidden=8, dec_hidden=8,
                                                    attn_dim=8, dec_emb=4)).eval()
    with torch.no_grad():
        p.decoder.out.bias[3] = 50.0  # the model always wants "apple" first
    enc = p.encode(*p.tokenize(["a"]))
    first = p.sample(enc, k=3000, max_len=5, epsilon=1.0,
                     generator=torch.Generator().manual_seed(0)).tokens[:, 0]
    counts = torch.bincount(first, minlength=len(p.formulas))[3:9].float()
    assert (counts / 3000 - 1 / 6).abs().max() < 0.03
    greedy_first = p.greedy(enc, 5).tokens[0, 0].item()
    assert greedy_first == 3


def teacher_forced_coverage(parser, enc, targets):
    """``[N, T]`` attention each source word receives while ``targets`` are read, up to EOS."""
    ctx = parser.decoder.context(enc)
    h, c, prev = ctx.h, ctx.c, torch.full_like(targets[:, 0], BOS)
    cover = torch.zeros(ctx.mask.shape)
    for t in range(targets.shape[1]):
        _, h, c, alpha = parser.decoder.step(prev, h, c, ctx)
        cover += alpha * (targets[:, t] != PAD)[:, None]
        prev = targets[:, t]
    return cover


@pytest.fixture(scope="module")
def short_parser(parser):
    """The peaked model, with EOS favoured: its beams mix short and budget-long formulas."""
    p = copy.deepcopy(parser)
    with torch.no_grad():
        p.decoder.out.bias[EOS] += 2.0
    return p


@pytest.mark.parametrize("alpha,beta", [(1.5, 0.0), (0.0, 0.7), (0.6, 0.3)])
def test_beam_penalties_rescore_the_same_hypotheses(short_parser, enc, alpha, beta):
    parser = short_parser
    plain, plain_scores = parser.beam(enc, 9, width=6)
    tokens, scores = parser.beam(enc, 9, width=6, length_penalty=alpha, coverage=beta)
    assert (scores[:, :-1] >= scores[:, 1:]).all()  # best first under the penalised score
    assert not torch.equal(tokens, plain)  # the penalties reorder some beam
    for i in range(len(SENTENCES)):  # a permutation of the unpenalised beam
        assert sorted(map(tuple, plain[i].tolist())) == sorted(map(tuple, tokens[i].tolist()))
    alive = torch.isfinite(scores)
    assert alive.sum() == torch.isfinite(plain_scores).sum()
    flat, rows = tokens[alive], alive.nonzero()[:, 0]
    sub = Encoded(enc.memory[rows], enc.mask[rows], enc.final[:, rows])
    logp = parser.formula_log_prob(sub, flat, 9)
    lp = ((5.0 + (flat != PAD).sum(-1)) / 6.0) ** alpha
    cover = teacher_forced_coverage(parser, sub, flat)
    cp = cover.clamp(1e-6, 1.0).log().masked_fill(~sub.mask, 0.0).sum(-1)
    assert torch.allclose(scores[alive], logp / lp + beta * cp, atol=1e-4)
