"""The weak-supervision losses: REINFORCE's baselines and gradient direction, the IML
pseudo-gold memory, and the weighted maximum likelihood it trains with."""

import pytest
import torch
from tensordict import TensorDict

from ltl_torchrl.envs.parse_env import FormulaRewards, ParseEnv
from ltl_torchrl.losses import SupervisedLoss
from ltl_torchrl.losses.iml import PseudoGold
from ltl_torchrl.losses.reinforce import ParserReinforce, leave_one_out
from ltl_torchrl.ltl import parse
from ltl_torchrl.models import Parser, ParserConfig, WordVocab, make_parser_actor

TINY = ParserConfig(emb_dim=16, enc_hidden=16, dec_hidden=32, dec_emb=8, attn_dim=16,
                    glove=False, dropout=0.0)


def test_leave_one_out_subtracts_the_mean_of_the_other_samples():
    r = torch.tensor([[1.0, 0.0, 0.0, 0.0], [0.5, 0.5, 0.5, 0.5]])[..., None]
    a = leave_one_out(r)[..., 0]
    assert torch.allclose(a[0], torch.tensor([1.0, -1 / 3, -1 / 3, -1 / 3]))
    assert torch.allclose(a[1], torch.zeros(4))
    with pytest.raises(ValueError, match="at least 2"):
        leave_one_out(r[:, :1])


def _reinforce_setup(baseline):
    torch.manual_seed(0)
    words = WordVocab.build(["get the apple"])
    parser = Parser(words, TINY)
    target = parse("F apple")
    # reward 1 for exactly `F apple`, 0 otherwise (any scorer works through FormulaRewards)
    rewards = lambda commands, formulas: torch.tensor(  # noqa: E731
        [float(f == target) for f in formulas])
    env = ParseEnv([words.encode("get the apple")], rewards, vocab=parser.formulas, max_len=4,
                   batch_size=[1, 16], seed=0)
    actor = make_parser_actor(parser, max_len=4, epsilon=0.3)
    loss = ParserReinforce(actor, parser, 1, baseline=baseline, gen_coeff=0.0)
    return parser, env, actor, loss, target


@pytest.mark.parametrize("baseline", ["mean", "learned"])
def test_reinforce_raises_the_probability_of_the_rewarded_formula(baseline):
    parser, env, actor, loss, target = _reinforce_setup(baseline)
    ids = torch.tensor([parser.formulas.encode(target) + [0, 0]])
    tokens, length = parser.tokenize(["get the apple"])

    def logp():
        with torch.no_grad():
            return parser.formula_log_prob(parser.encode(tokens, length), ids, 4).item()

    before = logp()
    optim = torch.optim.Adam(list(parser.parameters()) + list(loss.critic.parameters()), 1e-2)
    for _ in range(30):
        td = env.rollout(1, actor)
        out = loss(td)
        assert ("loss_value" in out.keys()) == (baseline == "learned")
        optim.zero_grad()
        sum(v for k, v in out.items() if k.startswith("loss_")).backward()
        optim.step()
    assert logp() > before + 1.0, (before, logp())


def test_reinforce_rejects_an_unknown_baseline():
    parser = Parser(WordVocab.build(["go"]), TINY)
    with pytest.raises(ValueError, match="baseline"):
        ParserReinforce(make_parser_actor(parser), parser, 1, baseline="median")


def test_pseudo_gold_keeps_the_best_positive_formulas_per_command():
    m = PseudoGold(size=2)
    f = [parse(s) for s in ("F apple", "G apple", "F pear", "F flag", "flag")]
    assert m.update([0, 0, 0, 1], f[:3] + [f[4]], [0.25, 0.5, 0.75, 0.0]) == 3
    assert [str(x) for x, _ in m.formulas(0)] == ["F pear", "G apple"]
    assert m.formulas(1) == [] and len(m) == 1
    assert m.update([0], [f[3]], [0.125]) == 0  # worse than both: not kept
    assert m.update([0, 0], [f[1], None], [0.9, 1.0]) == 0  # known formula, missing formula
    rows = m.rows("uniform")
    assert [(c, str(x), w) for c, x, w in rows] == [(0, "F pear", 0.5), (0, "G apple", 0.5)]
    assert [w for *_, w in m.rows("reward")] == pytest.approx([0.6, 0.4])
    assert [str(x) for _, x, _ in m.rows("best")] == ["F pear"]
    with pytest.raises(ValueError, match="weighting"):
        m.rows("softmax")
    clone = PseudoGold(5)
    clone.load_state_dict(m.state_dict())
    assert clone.formulas(0) == m.formulas(0) and clone.size == 2


def test_pseudo_gold_replay_buffer_rows_and_weighted_loss():
    words = WordVocab.build(["get the apple", "avoid the tree"])
    parser = Parser(words, TINY)
    tokens, lengths = parser.tokenize(["get the apple", "avoid the tree"])
    m = PseudoGold(size=3)
    fs = [parse("F apple"), parse("G apple"), parse("G tree")]
    m.update([0, 0, 1], fs, [0.5, 0.25, 1.0])
    rb = m.replay_buffer(tokens, lengths, parser.formulas, 6, batch_size=8, weighting="uniform")
    batch = rb.sample()
    assert len(rb) == 2 and batch["target"].shape == (2, 3, 7)
    assert sorted(batch["command"].tolist()) == [0, 1]
    assert sorted(batch["weight"].sum(-1).tolist()) == pytest.approx([1.0, 1.0])
    assert PseudoGold().replay_buffer(tokens, lengths, parser.formulas, 6, 8) is None
    # recombined rows join with weight 1 on their own token rows; skipped commands drop out
    tokens3, lengths3 = parser.tokenize(["get the apple", "avoid the tree",
                                         "get the apple and avoid the tree"])
    rb = m.replay_buffer(tokens3, lengths3, parser.formulas, 6, batch_size=8,
                         extra=[(2, parse("F apple & G tree"))], skip={1})
    rows = rb.sample()
    assert sorted(rows["command"].tolist()) == [0, 2]
    joined = rows[rows["command"] == 2]
    assert joined["weight"][0].tolist() == [1.0, 0.0, 0.0]
    assert torch.equal(joined["tokens"][0, : int(joined["length"][0])],
                       tokens3[2, : int(lengths3[2])])
    assert joined["target"][0, 0].tolist()[:6] == parser.formulas.encode(
        parse("F apple & G tree"))[:6]
    assert m.replay_buffer(tokens, lengths, parser.formulas, 6, 8, skip={0, 1}) is None
    # [B, M, L] targets with weights = the same rows flattened (zero-weight slots drop out)
    loss = SupervisedLoss(parser, max_len=6)
    grouped = loss(batch)["loss_parser"].item()
    flat = TensorDict(
        tokens=tokens[[0, 0, 1]], length=lengths[[0, 0, 1]],
        target=torch.tensor([parser.formulas.encode(f) + [0] * (7 - f.size - 1) for f in fs]),
        weight=torch.tensor([0.5, 0.5, 1.0]), batch_size=[3])
    assert grouped == pytest.approx(loss(flat)["loss_parser"].item(), rel=1e-5)


def test_marginal_loss_is_the_log_of_the_summed_probabilities():
    """``marginal=True`` is ``-log Σ_m w_m p(z_m | x)``: training puts the mass on the set, in
    any split (the weighted log-likelihood splits it by the weights)."""
    fs = [parse("F apple"), parse("G apple")]

    def fit(marginal: bool) -> torch.Tensor:
        torch.manual_seed(0)
        parser = Parser(WordVocab.build(["get the apple"]), TINY)
        tokens, length = parser.tokenize(["get the apple"])
        target = torch.tensor([[parser.formulas.encode(f) + [0] * (7 - f.size - 1) for f in fs]])
        batch = TensorDict(tokens=tokens, length=length, target=target,
                           weight=torch.tensor([[0.5, 0.5]]), batch_size=[1])

        def probs() -> torch.Tensor:
            one = SupervisedLoss(parser, max_len=6)
            return torch.stack([(-one(TensorDict(tokens=tokens, length=length,
                                                 target=target[:, m], batch_size=[1]))
                                 ["loss_parser"]).exp() for m in range(2)]).detach()

        loss = SupervisedLoss(parser, max_len=6, marginal=marginal)
        if marginal:
            assert loss(batch)["loss_parser"].item() == pytest.approx(
                -torch.log(0.5 * probs().sum()).item(), rel=1e-5)
        optim = torch.optim.Adam(parser.parameters(), lr=1e-2)
        for _ in range(60):
            optim.zero_grad()
            loss(batch)["loss_parser"].backward()
            optim.step()
        return probs()

    marginal, weighted = fit(True), fit(False)
    assert marginal.sum() > 0.9, marginal
    assert weighted.min() > 0.3 and weighted.sum() > 0.9, weighted


def test_formula_distribution_budget_caps_sampled_length_and_pads():
    parser = Parser(WordVocab.build(["get the apple"]), TINY)
    env = ParseEnv([parser.words.encode("get the apple")], FormulaRewards([[[set()]]]),
                   vocab=parser.formulas, max_len=12, batch_size=[1, 64], seed=0)
    actor = make_parser_actor(parser, max_len=12, epsilon=1.0, budget=3)
    td = env.rollout(1, actor)
    assert td["action"].shape[-1] == 13
    sizes = [f.size for f in env.formulas(td["action"])]
    assert max(sizes) <= 3 and len(set(sizes)) > 1
    lp = actor.get_dist(td[..., 0]).log_prob(td["action"][..., 0, :])
    assert torch.isfinite(lp).all()


def test_pseudo_gold_ranks_by_scores_keeps_a_pool_and_rescores():
    m = PseudoGold(size=1, keep=3)
    f = [parse(s) for s in ("F apple", "G apple", "F pear", "F tree")]
    # ranked by score, not reward: the pool holds 3, the best-scored one is the pseudo-gold
    scores = {"F apple": -3.0, "G apple": -1.0, "F pear": -2.0, "F tree": -4.0}
    assert m.update([0] * 4, f, [0.9, 0.8, 0.7, 0.6],
                    lambda cs, fs, rs: [scores[str(x)] for x in fs]) == 3
    assert [str(x) for x, _ in m.formulas(0)] == ["G apple", "F pear", "F apple"]
    assert [(str(x), w) for _, x, w in m.rows()] == [("G apple", 1.0)]
    assert m.formulas(0)[0][1] == pytest.approx(0.8)  # rewards are kept beside the scores
    # rescoring reorders the pool: score(commands, formulas, rewards)
    m.rescore(lambda cs, fs, rs: [r if str(x) == "F apple" else 0.0
                                  for x, r in zip(fs, rs, strict=True)])
    assert [str(x) for _, x, _ in m.rows()] == ["F apple"]
    clone = PseudoGold(1)
    clone.load_state_dict(m.state_dict())
    assert clone.keep == 3 and clone.formulas(0) == m.formulas(0)
    with pytest.raises(ValueError, match="size <= keep"):
        PseudoGold(size=4, keep=2)


def test_a_memory_kept_by_reward_is_ordered_by_score_and_lists_its_ties():
    m = PseudoGold(size=1, keep=2, keep_by="reward")
    f = [parse(s) for s in ("F apple", "G apple", "G F apple", "apple")]
    words = {"F apple": -3.0, "G apple": -1.0, "G F apple": 0.0, "apple": 5.0}
    score = lambda cs, fs, rs: [words[str(x)] for x in fs]  # noqa: E731
    assert m.update([0, 0], f[:2], [0.5, 0.5], score) == 2
    # a tie on reward does not evict, however well it scores; a better reward does
    assert m.update([0], [f[3]], [0.5], score) == 0
    assert m.update([0], [f[2]], [0.75], score) == 1
    assert [str(x) for x, _ in m.formulas(0)] == ["G F apple", "G apple"]
    assert [str(x) for x in m.tied(0)] == ["G F apple"]
    m.update([1, 1], f[:2], [0.5, 0.5 * (1 - 1e-7)], score)
    assert {str(x) for x in m.tied(1)} == {"F apple", "G apple"} and m.tied(2) == []
    with pytest.raises(ValueError, match="keep_by"):
        PseudoGold(keep_by="words")


def test_with_ties_a_better_scored_tie_replaces_the_worst_scored_one():
    m = PseudoGold(size=1, keep=2, keep_by="reward")
    f = [parse(s) for s in ("F apple", "G apple", "apple", "X apple")]
    words = {"F apple": -3.0, "G apple": -1.0, "apple": 5.0, "X apple": -9.0}
    score = lambda cs, fs, rs: [words[str(x)] for x in fs]  # noqa: E731
    m.update([0, 0], f[:2], [0.5, 0.5], score)
    assert m.update([0], [f[3]], [0.5], score, ties=True) == 0  # scores below both: stays out
    assert m.update([0], [f[2]], [0.5], score, ties=True) == 1  # evicts F apple (-3)
    assert {str(x) for x in m.memory[0]} == {"apple", "G apple"}
    assert m.update([0], [f[0]], [0.25], score, ties=True) == 0  # a lower reward never enters


def test_describer_learns_that_a_formula_naming_every_object_explains_the_command():
    """Fitted to (formula, command) rows, p(x | z) prefers for a new command the formula that
    names both of its objects over ones that leave one out or name another."""
    from ltl_torchrl.losses.iml import DescriberLoss
    from ltl_torchrl.ltl import Vocabulary
    from ltl_torchrl.models.describer import Describer

    torch.manual_seed(0)
    objects = ["apple", "pear", "tree", "flag", "house", "orange"]
    pairs = [(a, b) for a in objects for b in objects if a < b]
    held = ("flag", "pear")
    train = [p for p in pairs if p != held]
    sentences = [f"go to the {a} and then to the {b}" for a, b in train]
    formulas = Vocabulary()
    words = WordVocab.build(sentences)
    x, _ = words.encode_batch(sentences)
    z = torch.as_tensor(formulas.encode_batch([parse(f"F ({a} & F {b})") for a, b in train]))
    d = Describer(len(formulas), len(words), hidden=32, dropout=0.0)
    loss = DescriberLoss(d)
    optim = torch.optim.Adam(d.parameters(), lr=1e-2)
    td = TensorDict(tokens=x, target=z[:, None], weight=torch.ones(len(train), 1),
                    batch_size=[len(train)])
    first = None
    for _ in range(150):
        out = loss(td)
        first = first if first is not None else out["loss_describer"].item()
        optim.zero_grad()
        out["loss_describer"].backward()
        optim.step()
    assert out["loss_describer"].item() < 0.5 * first
    d.eval()
    sentence = words.encode_batch([f"go to the {held[0]} and then to the {held[1]}"])[0]
    cands = [f"F ({held[0]} & F {held[1]})", f"F {held[0]}", f"F {held[1]}",
             f"F ({held[0]} & F house)"]
    zc = torch.as_tensor(formulas.encode_batch([parse(c) for c in cands]))
    with torch.no_grad():
        lp = d.log_prob(zc, sentence.expand(len(cands), -1))
    assert int(lp.argmax()) == 0, dict(zip(cands, lp.tolist(), strict=True))


def test_edit_round_rewards_the_likeliest_accepted_neighbours_of_each_best_formula():
    """The local search tries only neighbours that accept the demonstrations, the ``top`` most
    probable under the prior, pays the scorer for those alone, and skips commands without a
    memory."""
    from ltl_torchrl.losses.iml import edit_round
    from ltl_torchrl.ltl import BASE_ATOMS, neighbours

    to_flag = [{"closer_flag"}, {"closer_flag", "flag"}]
    scored = []

    def scorer(cs, fs):
        scored.extend(fs)
        return torch.full((len(fs),), 0.5)

    rewards = FormulaRewards([[to_flag], [to_flag]], scorer)
    m = PseudoGold(size=2, keep=4)
    m.update([0], [parse("flag | flag")], [0.5])
    # the prior likes `... & house` best (which the demonstration rejects: the house is never
    # reached), then short formulas naming the house: `flag | house` and `house | flag` win
    prior = lambda cs, fs: torch.tensor(  # noqa: E731
        [("house" in f.atoms()) * (1.0 + 10.0 * (f.op == "&")) - 0.01 * f.size for f in fs])
    counts = edit_round(m, lambda f: neighbours(f, BASE_ATOMS), rewards, prior, top=2)
    assert counts["edit_rewarded"] == 2 == len(scored) and counts["edit_added"] == 2
    assert counts["edit_accepted"] > 2
    assert all(rewards.accepted(0, f) and "house" in f.atoms() and f.size == 3 for f in scored)
    assert len(m.memory) == 1 and len(m.memory[0]) == 3  # command 1 has no memory: not searched
    # the rewarded formulas are remembered, so the next round tries others
    edit_round(m, lambda f: neighbours(f, BASE_ATOMS), rewards, prior, top=2)
    assert len(set(scored)) == len(scored) == 4
