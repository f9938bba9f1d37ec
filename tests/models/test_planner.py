"""The batched compositional planner against an unbatched node-by-node reference."""

import random

import pytest
import torch
from _planner_trees import grounded, random_formula, random_obs, reference_step
from tensordict import TensorDict
from torchrl.modules import set_recurrent_mode

from ltl_torchrl.envs.formula_tensors import tree_tensors
from ltl_torchrl.ltl.parser import parse
from ltl_torchrl.models.planner import CompositionalPlanner
from ltl_torchrl.models.planner_arch import (
    EMBED_KEY,
    HIDDEN_KEY,
    OUT_KEY,
    PlannerConfig,
    flatten_observation,
)
from ltl_torchrl.models.planner_checkpoint import load_planner, save_planner
from ltl_torchrl.models.planner_modules import make_planner_actor_critic

TREE = ("op", "children", "parent", "height", "num_nodes")


def make_net(seed=0, scale=None, dtype=torch.float32, **kw):
    """A planner with all weights drawn from N(0, scale), so that mistakes show in the outputs
    (``scale=None``: the default initialisation, with a non-trivial actor head)."""
    torch.manual_seed(seed)
    net = CompositionalPlanner(**kw).to(dtype)
    with torch.no_grad():
        params = net.parameters() if scale is not None else net.actor.parameters()
        for p in params:
            p.normal_(0.0, scale or 0.3)
    return net


def mixed_formulas(n, seed=0):
    rng = random.Random(seed)
    forms = [parse("F apple"), parse("apple"), grounded(parse("G (apple | tree) & F flag"))]
    while len(forms) < n:
        f = random_formula(rng, rng.randint(1, 5))
        forms.append(grounded(f) if rng.random() < 0.5 else f)
    return forms[:n]


def tree_of(forms, m):
    f = tree_tensors(forms, m)["formula"]
    return {k: f[k] for k in TREE}


@pytest.mark.parametrize(
    "dtype, scale, tol, memory",
    [(torch.float32, None, 1e-5, 0), (torch.float64, 0.3, 1e-10, 0),
     (torch.float64, 0.1, 1e-10, 16)],
    ids=["float32-default-init", "float64-large-weights", "float64-memory"],
)
def test_batched_equals_unbatched_reference(dtype, scale, tol, memory):
    net = make_net(scale=scale, dtype=dtype, memory_hidden=memory)
    forms = mixed_formulas(12)
    m = max(f.size for f in forms) + 3
    tree = tree_of(forms, m)
    gen = torch.Generator().manual_seed(1)
    hidden = out = None
    ref_state = [({}, {}) for _ in forms]

    def close(a, b):
        torch.testing.assert_close(a, b, atol=tol, rtol=tol)

    for _t in range(4):
        obs = flatten_observation(**random_obs(gen, len(forms), memory=bool(memory))).to(dtype)
        with torch.no_grad():
            logits, value, hidden, out = net(obs, tree, hidden, out)
            for i, f in enumerate(forms):
                r_logits, r_value, rh, ro = reference_step(net, f, obs[i], *ref_state[i])
                ref_state[i] = (rh, ro)
                close(logits[i], r_logits)
                close(value[i], r_value)
                n = f.size
                close(hidden[i, :n], torch.stack([rh[j] for j in range(n)]))
                close(out[i, :n], torch.stack([ro[j] for j in range(n)]))
                assert (hidden[i, n:] == 0).all() and (out[i, n:] == 0).all()
        assert logits.std() > 0.1  # the comparison is not between near-zero numbers


def test_batch_rows_equal_batch_of_one():
    net = make_net(1)
    forms = mixed_formulas(9, seed=3)
    m = max(f.size for f in forms)
    obs = flatten_observation(**random_obs(torch.Generator().manual_seed(2), len(forms)))
    with torch.no_grad():
        logits, value, hidden, _ = net(obs, tree_of(forms, m))
        for i, f in enumerate(forms):
            l1, v1, h1, _ = net(obs[i:i + 1], tree_of([f], m))
            torch.testing.assert_close(logits[i:i + 1], l1, atol=1e-5, rtol=1e-5)
            torch.testing.assert_close(hidden[i:i + 1], h1, atol=1e-5, rtol=1e-5)


def test_gradients_equal_reference():
    net = make_net(2, scale=0.3, dtype=torch.float64)
    forms = mixed_formulas(6, seed=4)
    m = max(f.size for f in forms)
    tree = tree_of(forms, m)
    gen = torch.Generator().manual_seed(3)
    obs = [flatten_observation(**random_obs(gen, len(forms))).double() for _ in range(3)]
    w = torch.randn(5, generator=gen, dtype=torch.float64)

    net.zero_grad()
    hidden = out = None
    loss = 0.0
    for o in obs:
        logits, value, hidden, out = net(o, tree, hidden, out)
        loss = loss + (logits @ w).sum() + value.sum()
    loss.backward()
    batched = {k: p.grad.clone() for k, p in net.named_parameters()}

    net.zero_grad()
    loss = 0.0
    for i, f in enumerate(forms):
        st = ({}, {})
        for o in obs:
            lg, v, *st = reference_step(net, f, o[i], *st)
            loss = loss + lg @ w + v.sum()
    loss.backward()
    for k, p in net.named_parameters():
        torch.testing.assert_close(batched[k], p.grad, atol=1e-9, rtol=1e-9, msg=k)


def test_is_init_zeroes_the_state():
    net = make_net(3)
    forms = mixed_formulas(6, seed=5)
    m = max(f.size for f in forms)
    tree = tree_of(forms, m)
    obs = flatten_observation(**random_obs(torch.Generator().manual_seed(4), len(forms)))
    hidden, out = torch.randn(6, m, 64), torch.randn(6, m, 32)
    is_init = torch.tensor([True, False, True, False, False, True]).unsqueeze(-1)
    with torch.no_grad():
        got = net(obs, tree, hidden, out, is_init)
        fresh = net(obs, tree)
        carried = net(obs, tree, hidden, out)
    rows = is_init.squeeze(-1)
    for g, f, c in zip(got, fresh, carried, strict=True):
        torch.testing.assert_close(g[rows], f[rows])
        torch.testing.assert_close(g[~rows], c[~rows])
    assert not torch.allclose(fresh[0][~rows], carried[0][~rows])


def make_episode_batch(n=5, t_len=7, m=None, seed=0):
    """A [N, T] batch like a collector's: formulas change where is_init is set."""
    gen = torch.Generator().manual_seed(seed)
    first, second = mixed_formulas(n, seed), mixed_formulas(n, seed + 100)
    m = m or max(f.size for f in first + second)
    steps = []
    reset_at = 3
    for t in range(t_len):
        forms = [second[i] if (t >= reset_at and i % 2 == 0) else first[i] for i in range(n)]
        is_init = torch.tensor([t == 0 or (t == reset_at and i % 2 == 0) for i in range(n)])
        td = TensorDict(random_obs(gen, n), batch_size=[n])
        td.update(tree_tensors(forms, m))
        td["is_init"] = is_init.unsqueeze(-1)
        steps.append(td)
    return torch.stack(steps, 1), m


@pytest.mark.parametrize("action", ["categorical", "one_hot"])
def test_sequence_mode_equals_step_by_step(action):
    net = make_net(4)
    data, m = make_episode_batch()
    n, t_len = data.batch_size
    ac = make_planner_actor_critic(net, max_nodes=m, action=action)
    policy, critic = ac.get_policy_operator(), ac.get_value_operator()
    # as a collector: step t reads the state written at step t-1 into ("next", ...)
    hidden, out = torch.randn(n, m, 64), torch.randn(n, m, 32)  # is_init at t=0 discards it
    with torch.no_grad(), set_recurrent_mode(False):
        stepped = []
        for t in range(t_len):
            td = data[:, t].clone()
            td[HIDDEN_KEY], td[OUT_KEY] = hidden, out
            policy(td)
            critic(td)
            hidden, out = td["next", HIDDEN_KEY], td["next", OUT_KEY]
            stepped.append(td)
        stepped = torch.stack(stepped, 1)
    replay = stepped.exclude(EMBED_KEY, "logits", "state_value", "next")
    with torch.no_grad(), set_recurrent_mode(True):
        ac(replay)
        log_prob = policy.get_dist(replay).log_prob(stepped["action"])
    torch.testing.assert_close(replay[EMBED_KEY], stepped[EMBED_KEY], atol=1e-5, rtol=1e-5)
    torch.testing.assert_close(replay["state_value"], stepped["state_value"], atol=1e-5,
                               rtol=1e-5)
    torch.testing.assert_close(replay["next", HIDDEN_KEY], stepped["next", HIDDEN_KEY],
                               atol=1e-5, rtol=1e-5)
    torch.testing.assert_close(log_prob, stepped["action_log_prob"], atol=1e-5, rtol=1e-5)
    expected_action_shape = (n, t_len) if action == "categorical" else (n, t_len, 5)
    assert stepped["action"].shape == expected_action_shape
    # sequential mode on [N, T] data = values from the stored states (the GAE workaround)
    with torch.no_grad(), set_recurrent_mode(False):
        again = critic(stepped.exclude("state_value").clone())
    torch.testing.assert_close(again["state_value"], stepped["state_value"], atol=1e-5,
                               rtol=1e-5)


def test_sequence_mode_starts_from_stored_state():
    net = make_net(5)
    data, m = make_episode_batch(seed=1)
    n = data.batch_size[0]
    data["is_init"][:, 0] = False
    data[HIDDEN_KEY] = torch.randn(*data.batch_size, m, 64)
    data[OUT_KEY] = torch.randn(*data.batch_size, m, 32)
    trunk = make_planner_actor_critic(net, m).module[0]
    with torch.no_grad(), set_recurrent_mode(True):
        seq = trunk(data.clone())
    with torch.no_grad():
        tree = {k: data["formula", k][:, 0] for k in TREE}
        obs = flatten_observation(*(data[k][:, 0] for k in ("window", "inventory", "facing")))
        _, _, h, _ = net(obs, tree, data[HIDDEN_KEY][:, 0], data[OUT_KEY][:, 0])
    torch.testing.assert_close(seq["next", HIDDEN_KEY][:, 0], h)
    assert seq[EMBED_KEY].shape == (n, data.batch_size[1], 64)


def test_primer_and_missing_state():
    net = CompositionalPlanner(rnn_hidden=16, out_state=8, obs_hidden=12)
    ac = make_planner_actor_critic(net, max_nodes=10)
    primer = ac.module[0].make_tensordict_primer()
    assert primer.primers[HIDDEN_KEY].shape == (10, 16)
    assert primer.primers[OUT_KEY].shape == (10, 8)
    td = TensorDict(random_obs(torch.Generator().manual_seed(0), 3), batch_size=[3])
    td.update(tree_tensors([parse("F apple")] * 3, 10))
    ac(td)  # no state, no is_init: a fresh start
    assert td["action"].shape == (3,) and td["state_value"].shape == (3, 1)
    assert td["next", HIDDEN_KEY].shape == (3, 10, 16)


def test_checkpoint_roundtrip_and_architecture_check(tmp_path):
    net = make_net(6)
    path = tmp_path / "planner.pt"
    save_planner(net, path, step=3)
    loaded = load_planner(path)
    assert loaded.config == net.config
    for (k, a), (_, b) in zip(net.state_dict().items(), loaded.state_dict().items(),
                              strict=True):
        if isinstance(a, torch.Tensor):
            assert torch.equal(a, b), k

    other = CompositionalPlanner(rnn_hidden=32, out_state=16)
    with pytest.raises(ValueError, match=r"another architecture.*rnn_hidden: stored 32"):
        net.load_state_dict(other.state_dict())
    raw = {k: v for k, v in other.state_dict().items() if k != "_extra_state"}
    with pytest.raises(ValueError, match=r"another architecture.*gru_w_hh: stored \(19, 96, 32\)"):
        net.load_state_dict(raw)
    with pytest.raises(ValueError, match=r"another architecture.*obs_hidden: stored 64 vs "
                                         r"planner 128"):
        load_planner(path, expected=PlannerConfig(obs_hidden=128))
    torch.save(net.state_dict(), tmp_path / "raw.pt")
    with pytest.raises(ValueError, match="not a planner checkpoint"):
        load_planner(tmp_path / "raw.pt")
    with pytest.raises(ValueError, match=r"another architecture.*memory_hidden: stored 8 vs "
                                         r"planner 0"):
        net.load_state_dict(CompositionalPlanner(memory_hidden=8).state_dict())


def test_an_observation_without_the_memory_a_planner_reads_fails_clearly():
    forms = mixed_formulas(3)
    tree = tree_of(forms, max(f.size for f in forms))
    gen = torch.Generator().manual_seed(0)
    plain, memory = random_obs(gen, 3), random_obs(gen, 3, memory=True)
    with pytest.raises(ValueError, match=r"with memory\) reads 1559 .* got 207.*memory=True"):
        CompositionalPlanner(memory_hidden=8)(flatten_observation(**plain), tree)
    with pytest.raises(ValueError, match=r"without memory\) reads 207 .* got 1559"):
        CompositionalPlanner()(flatten_observation(**memory), tree)


@pytest.mark.skipif(not torch.cuda.is_available(), reason="no CUDA device")
def test_cuda_matches_cpu():
    net = make_net(7)
    forms = mixed_formulas(8)
    m = max(f.size for f in forms)
    obs = flatten_observation(**random_obs(torch.Generator().manual_seed(0), len(forms)))
    tree = tree_of(forms, m)
    with torch.no_grad():
        cpu = net(obs, tree)
        gpu = net.to("cuda")(obs.cuda(), {k: v.cuda() for k, v in tree.items()})
    for a, b in zip(cpu, gpu, strict=True):
        torch.testing.assert_close(a, b.cpu(), atol=1e-4, rtol=1e-4)


def test_detach_state_cuts_gradients_through_time_only():
    forms = mixed_formulas(4, seed=8)
    m = max(f.size for f in forms)
    tree = tree_of(forms, m)
    gen = torch.Generator().manual_seed(8)
    obs = [flatten_observation(**random_obs(gen, 4)).requires_grad_() for _ in range(2)]
    grads, outputs = [], []
    for detach in (False, True):
        net = make_net(8, detach_state=detach)
        _, _, h, o = net(obs[0], tree)
        logits, _, _, _ = net(obs[1], tree, h, o)
        (g0,) = torch.autograd.grad(logits.sum(), obs[0], allow_unused=True)
        grads.append(torch.zeros_like(obs[0]) if g0 is None else g0)
        outputs.append(logits.detach())
    torch.testing.assert_close(outputs[0], outputs[1])
    assert grads[0].abs().sum() > 0 and grads[1].abs().sum() == 0
