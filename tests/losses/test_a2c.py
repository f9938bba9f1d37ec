"""The planner's A2C step: values from stored states, TorchRL GAE, A2CLoss on a shared trunk."""

import pytest
import torch
from torchrl.collectors import Collector
from torchrl.modules import set_recurrent_mode

from ltl_torchrl.losses import LOSS_KEYS, A2CConfig, PlannerA2C
from ltl_torchrl.models import CompositionalPlanner, make_planner_actor_critic
from ltl_torchrl.train.planner.utils import EnvConfig, make_env

M = 24
FORMULAS = ["F apple", "G (apple | tree) & F flag", "F (pear & F house)", "G F orange",
            "apple U tree"]


@pytest.fixture(scope="module")
def batch():
    """A collected [6, 24] batch with episode ends inside the rows, and its actor-critic."""
    torch.manual_seed(0)
    ac = make_planner_actor_critic(CompositionalPlanner(), max_nodes=M)
    env = make_env(EnvConfig(n_envs=6, max_nodes=M, formulas=FORMULAS), ac.trunk.net.config,
                   seed=0)
    collector = Collector(env, ac.get_policy_operator(), frames_per_batch=6 * 24,
                          total_frames=6 * 24)
    data = next(iter(collector))
    collector.shutdown()
    assert data["next", "done"].any() and data["is_init"][:, 1:].any()
    return ac, data


def test_values_are_the_stored_state_values_and_gae_matches_the_recursion(batch):
    ac, data = batch
    data = data.clone()
    a2c = PlannerA2C(ac, A2CConfig(gamma=0.9, lmbda=0.95))
    a2c.advantage(data)
    # reference: one critic step per frame from the stored states, current and next
    ref = data.exclude("state_value", "advantage", "value_target").clone()
    with torch.no_grad(), set_recurrent_mode(False):
        a2c.critic(ref)
        a2c.critic(ref["next"])
    torch.testing.assert_close(data["state_value"], ref["state_value"])
    torch.testing.assert_close(data["next", "state_value"], ref["next", "state_value"])
    # GAE by hand, backwards in time
    r = data["next", "reward"][..., 0]
    d = data["next", "done"][..., 0].float()
    v, v1 = ref["state_value"][..., 0], ref["next", "state_value"][..., 0]
    adv = torch.zeros_like(r)
    running = torch.zeros(r.shape[0])
    for t in reversed(range(r.shape[1])):
        delta = r[:, t] + 0.9 * (1 - d[:, t]) * v1[:, t] - v[:, t]
        running = delta + 0.9 * 0.95 * (1 - d[:, t]) * running
        adv[:, t] = running
    torch.testing.assert_close(data["advantage"][..., 0], adv, atol=1e-5, rtol=1e-5)
    torch.testing.assert_close(data["value_target"], data["advantage"] + data["state_value"])


def test_normalized_advantage_is_standardised(batch):
    ac, data = batch
    data = data.clone()
    PlannerA2C(ac, A2CConfig(normalize_advantage=True)).advantage(data)
    adv = data["advantage"]
    assert abs(adv.mean().item()) < 1e-4 and abs(adv.std().item() - 1) < 1e-2


@pytest.mark.parametrize("bptt", [True, False])
def test_loss_terms_and_gradients_reach_the_trunk(batch, bptt):
    ac, data = batch
    data = data.clone()
    a2c = PlannerA2C(ac, A2CConfig(bptt=bptt, entropy_coeff=0.1, critic_coeff=0.5))
    a2c.advantage(data)
    ac.zero_grad()
    losses = a2c(data)
    assert set(LOSS_KEYS) <= set(losses.keys())
    # the recomputed log-probs are the collected ones: the objective is -mean(A * log pi)
    expected = -(data["advantage"][..., 0] * data["action_log_prob"]).mean()
    torch.testing.assert_close(losses["loss_objective"], expected, atol=1e-5, rtol=1e-4)
    critic = 0.5 * (data["state_value"] - data["value_target"]).pow(2).mean()
    torch.testing.assert_close(losses["loss_critic"], critic, atol=1e-5, rtol=1e-4)
    sum(losses[k] for k in LOSS_KEYS).backward()
    net = ac.trunk.net
    assert net.obs_weight.grad.abs().sum() > 0 and net.gru_w_hh.grad.abs().sum() > 0
    assert net.actor.weight.grad.abs().sum() > 0 and net.critic.weight.grad.abs().sum() > 0


def test_bptt_reaches_earlier_steps_and_truncation_does_not(batch):
    """With BPTT the loss at step t depends on the recurrent weights through earlier steps."""
    ac, data = batch
    data = data.clone()
    a2c_full = PlannerA2C(ac, A2CConfig(bptt=True))
    a2c_full.advantage(data)
    grads = {}
    for bptt in (True, False):
        ac.zero_grad()
        losses = PlannerA2C(ac, A2CConfig(bptt=bptt))(data)
        sum(losses[k] for k in LOSS_KEYS).backward()
        grads[bptt] = ac.trunk.net.gru_w_hh.grad.clone()
    assert not torch.allclose(grads[True], grads[False])


def test_values_written_by_the_collector_policy_are_the_stored_state_values(batch):
    """``collector_policy`` adds ``state_value`` during collection; step 1 then keeps it, and
    the result equals recomputing every value from the stored states."""
    ac, data = batch
    a2c = PlannerA2C(ac, A2CConfig(gamma=0.9, lmbda=0.95))
    env = make_env(EnvConfig(n_envs=6, max_nodes=M, formulas=FORMULAS), ac.trunk.net.config,
                   seed=1)
    torch.manual_seed(1)
    collector = Collector(env, a2c.collector_policy(), frames_per_batch=6 * 24,
                          total_frames=6 * 24)
    with_values = next(iter(collector))
    collector.shutdown()
    assert "state_value" in with_values.keys() and "action_log_prob" in with_values.keys()
    assert with_values["next", "done"].any()
    recomputed = with_values.exclude("state_value").clone()
    a2c.advantage(with_values)
    a2c.advantage(recomputed)
    for key in ("state_value", ("next", "state_value"), "advantage", "value_target"):
        torch.testing.assert_close(with_values[key], recomputed[key], atol=1e-6, rtol=1e-5)


@pytest.mark.parametrize("bptt", [True, False])
def test_update_keys_give_the_same_losses(batch, bptt):
    ac, data = batch
    data = data.clone()
    a2c = PlannerA2C(ac, A2CConfig(bptt=bptt))
    a2c.advantage(data)
    rows = torch.tensor([0, 2, 5])
    small = data.select(*a2c.update_keys, strict=False)[rows]
    assert ("next", "planner_hidden") not in small.keys(True)
    full, part = a2c(data[rows]), a2c(small)
    for key in (*LOSS_KEYS, "entropy"):
        torch.testing.assert_close(full[key], part[key], atol=0, rtol=0)


def test_ppo_kind_at_the_collecting_weights_has_ratio_one(batch):
    """``kind="ppo"`` (ClipPPOLoss on the same heads): with the weights that collected the
    batch the ratio is 1, so the objective is -mean(A) and nothing is clipped; gradients
    reach the trunk."""
    ac, data = batch
    data = data.clone()
    a2c = PlannerA2C(ac, A2CConfig(kind="ppo", bptt=False, entropy_coeff=0.1))
    a2c.advantage(data)
    ac.zero_grad()
    losses = a2c(data.select(*a2c.update_keys, strict=False))
    torch.testing.assert_close(losses["loss_objective"], -data["advantage"].mean(),
                               atol=1e-5, rtol=1e-4)
    assert losses["clip_fraction"].item() == 0.0
    sum(losses[k] for k in LOSS_KEYS).backward()
    assert ac.trunk.net.gru_w_hh.grad.abs().sum() > 0
    with pytest.raises(ValueError, match="kind"):
        PlannerA2C(ac, A2CConfig(kind="sac"))
