"""Behaviour cloning of the oracle: the loss is the teacher-forced likelihood that ``score``
computes, its critic target is the demonstration's return, batches group similar lengths, and a
few steps of it teach a planner a task."""

import torch

from ltl_torchrl.envs.formula_tensors import FORMULA_KEY
from ltl_torchrl.envs.maps import layout_to_maps
from ltl_torchrl.losses.imitation import IMITATION_KEYS, PlannerImitation, length_batches
from ltl_torchrl.ltl import ACTIONS, parse
from ltl_torchrl.models import CompositionalPlanner, score
from ltl_torchrl.models.planner_api import replay_observations, teacher_forced
from ltl_torchrl.train.planner.utils import (
    EnvConfig,
    EvalItem,
    draw_feasible_maps,
    make_demos,
    run_episodes,
)


def demos(n=24, seed=0, **env):
    return make_demos(EnvConfig(max_nodes=24, class_max_size=10, general_max_size=6, **env), n,
                      seed)


def test_demos_are_deterministic_oracle_solutions_of_training_formulas():
    a, b = demos(seed=3), demos(seed=3)
    assert (a == b).all()
    assert not (demos(seed=4)["action"] == a["action"]).all()
    assert (a["length"] >= 1).all()
    steps = torch.arange(a["action"].shape[1])
    assert (a["action"][steps >= a["length"].unsqueeze(-1)] == 0).all()  # zero padding


def test_loss_is_the_mean_negative_score_of_the_demonstrations():
    torch.manual_seed(0)
    net = CompositionalPlanner()
    td = demos(n=6)
    loss = PlannerImitation(net)(td)
    assert set(IMITATION_KEYS) <= set(loss.keys())
    maps = layout_to_maps(td["grid"], td["agent"], td["facing"])
    actions = [td["action"][i, :k].tolist() for i, k in enumerate(td["length"].tolist())]
    logp = score(net, list(td["formula_text"]), maps, actions, grounded=True)
    torch.testing.assert_close(loss["loss_imitation"], -torch.cat(logp).mean(), rtol=1e-5,
                               atol=1e-6)


def test_tied_labels_score_the_set_and_unlabelled_states_are_left_out():
    """DAgger labels: with two optimal actions the loss is -log(p(a) + p(b)), and a state of
    distance 0 (no continuation) adds nothing."""
    torch.manual_seed(0)
    net = CompositionalPlanner()
    td = demos(n=6)
    steps = torch.arange(td["action"].shape[1])
    labelled = steps < td["length"].unsqueeze(-1)
    other = (td["action"] + 1) % len(ACTIONS)
    optimal = td["optimal"].clone()
    optimal[labelled, other[labelled]] = True
    distance = td["distance"].clone()
    distance[:, 1] = 0  # the second state of every row: unlabelled
    td = td.set("optimal", optimal & (distance > 0).unsqueeze(-1)).set("distance", distance)
    loss = PlannerImitation(net)(td)
    t_len = int(td["length"].max())
    obs = replay_observations(td["grid"], td["agent"], td["facing"], td["action"][:, :t_len])
    p = torch.softmax(net.actor(teacher_forced(net, obs, td[FORMULA_KEY])), -1)
    a, b = td["action"][:, :t_len], other[:, :t_len]
    both = p.gather(-1, a.unsqueeze(-1))[..., 0] + p.gather(-1, b.unsqueeze(-1))[..., 0]
    keep = (distance > 0)[:, :t_len]
    torch.testing.assert_close(loss["loss_imitation"], -both.log()[keep].mean())
    hit = optimal[:, :t_len].gather(-1, p.argmax(-1, keepdim=True))[..., 0]
    torch.testing.assert_close(loss["accuracy"], hit[keep].float().mean())


def test_critic_target_is_the_discounted_return_of_the_demonstration():
    torch.manual_seed(0)
    net = CompositionalPlanner()
    td = demos(n=8)
    gamma, coeff = 0.8, 2.0
    loss = PlannerImitation(net, gamma=gamma, critic_coeff=coeff)(td)
    t_len = int(td["length"].max())
    obs = replay_observations(td["grid"], td["agent"], td["facing"], td["action"][:, :t_len])
    value = net.critic(teacher_forced(net, obs, td[FORMULA_KEY]))
    errs = []
    for i, k in enumerate(td["length"].tolist()):
        target = torch.tensor([gamma ** (k - 1 - t) for t in range(k)])
        errs.append((value[i, :k, 0] - target) ** 2)
    torch.testing.assert_close(loss["loss_critic"], coeff * torch.cat(errs).mean())


def test_length_batches_cover_every_row_once_with_similar_lengths():
    length = torch.randint(1, 21, (1000,), generator=torch.Generator().manual_seed(0))
    batches = length_batches(length, 64, torch.Generator().manual_seed(1))
    rows = torch.cat(batches)
    assert sorted(rows.tolist()) == list(range(1000))
    spread = max(int(length[b].max() - length[b].min()) for b in batches)
    assert spread <= 2  # random batches of 64 would span nearly 1..20
    again = length_batches(length, 64, torch.Generator().manual_seed(1))
    assert all(torch.equal(x, y) for x, y in zip(batches, again, strict=True))


def test_a_few_imitation_steps_teach_a_task():
    """``F tree``: 60 Adam steps on 256 oracle demonstrations lift greedy success on 48 fresh
    feasible maps well above the untrained planner's."""
    torch.manual_seed(0)
    found = draw_feasible_maps([parse("F tree")] * 48, torch.Generator().manual_seed(9))
    items = [EvalItem("F tree", "guarantee", m) for m, _ in filter(None, found)]
    net = CompositionalPlanner()
    before = sum(run_episodes(net, items, greedy=True)[0]) / len(items)
    td = demos(n=256, formulas=["F tree"])
    loss_fn = PlannerImitation(net)
    optim = torch.optim.Adam(net.parameters(), lr=3e-3)
    gen = torch.Generator().manual_seed(0)
    for _ in range(15):
        for rows in length_batches(td["length"], 64, gen):
            losses = loss_fn(td[rows])
            optim.zero_grad()
            (losses["loss_imitation"] + losses["loss_critic"]).backward()
            optim.step()
    after = sum(run_episodes(net, items, greedy=True)[0]) / len(items)
    assert after >= 0.6 and after >= before + 0.3, (before, after)


def test_critic_term_trains_the_critic_head_only():
    """The value regression leaves every other parameter's gradient as the likelihood's."""
    torch.manual_seed(0)
    net = CompositionalPlanner()
    td = demos(n=8)

    def grads(with_critic: bool) -> dict[str, torch.Tensor]:
        net.zero_grad()
        loss = PlannerImitation(net)(td)
        (loss["loss_imitation"] + with_critic * loss["loss_critic"]).backward()
        return {k: p.grad.clone() for k, p in net.named_parameters() if p.grad is not None}

    plain, both = grads(False), grads(True)
    assert set(plain) == set(both) and len(plain) > 2
    for k, g in plain.items():
        if not k.startswith("critic."):
            torch.testing.assert_close(both[k], g)
    assert both["critic.weight"].abs().sum() > 0 == plain["critic.weight"].abs().sum()
