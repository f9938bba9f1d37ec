"""The planner inside TorchRL: task env + FormulaTrees + primer, a collector, an A2C loss."""

import torch
from torchrl.collectors import Collector
from torchrl.envs import Compose, InitTracker, TransformedEnv
from torchrl.envs.utils import check_env_specs
from torchrl.modules import set_recurrent_mode
from torchrl.objectives import A2CLoss
from torchrl.objectives.value import GAE

from ltl_torchrl.envs import CraftTaskEnv
from ltl_torchrl.envs.formula_tensors import FormulaTrees, tree_tensors
from ltl_torchrl.ltl import parse
from ltl_torchrl.models import HIDDEN_KEY, CompositionalPlanner, make_planner_actor_critic

FORMULAS = ["F apple", "G (apple | tree) & F flag", "F (pear & F house)", "G F orange",
            "apple U tree"]
M = 24


def make_env(ac, n=6, seed=0):
    base = CraftTaskEnv(formulas=[parse(f) for f in FORMULAS], batch_size=[n], seed=seed)
    return TransformedEnv(
        base, Compose(InitTracker(), FormulaTrees(M), ac.module[0].make_tensordict_primer())
    )


def test_collect_replay_and_a2c_loss():
    torch.manual_seed(0)
    ac = make_planner_actor_critic(CompositionalPlanner(), max_nodes=M)
    env = make_env(ac)
    check_env_specs(env)
    policy, critic = ac.get_policy_operator(), ac.get_value_operator()
    collector = Collector(env, policy, frames_per_batch=6 * 30, total_frames=6 * 30)
    data = next(iter(collector))
    collector.shutdown()
    assert data.batch_size == (6, 30)
    assert data["is_init"].sum() > 6  # episodes restarted inside the batch
    assert data["next", HIDDEN_KEY].shape == (6, 30, M, 64)
    # the formula rows match the env's registry at every step, across resets
    registry = env.base_env.task_formulas
    ids = data["formula_id"].reshape(-1).tolist()
    expected = tree_tensors([registry[i] for i in ids], M)["formula"]
    for key in ("op", "children", "parent", "height", "num_nodes"):
        assert torch.equal(data["formula", key].flatten(0, 1), expected[key]), key
        assert torch.equal(data["next", "formula", key], data["formula", key]), key
    assert len(set(ids)) > 1

    # recurrent replay reproduces the collected log-probs (resets inside rows)
    replay = data.exclude("logits", "action_log_prob", "planner_embedding").clone()
    with torch.no_grad(), set_recurrent_mode(True):
        lp = policy.get_dist(replay).log_prob(data["action"])
    torch.testing.assert_close(lp, data["action_log_prob"], atol=1e-5, rtol=1e-5)

    # value targets from the stored states, step by step (docs: the GAE workaround)
    with torch.no_grad(), set_recurrent_mode(False):
        critic(data)
        critic(data["next"])
    assert data["next", "state_value"].shape == (6, 30, 1)
    values = data["state_value"].clone(), data["next", "state_value"].clone()
    GAE(gamma=0.9, lmbda=0.95, value_network=critic, skip_existing=True)(data)
    assert torch.equal(data["state_value"], values[0])  # skipped: the stored-state values stay
    assert torch.equal(data["next", "state_value"], values[1])
    assert data["value_target"].shape == (6, 30, 1)
    loss_fn = A2CLoss(policy, critic, entropy_coeff=0.1, critic_coeff=0.5)
    with set_recurrent_mode(True):
        losses = loss_fn(data)
    total = losses["loss_objective"] + losses["loss_critic"] + losses["loss_entropy"]
    total.backward()
    net = ac.module[0].net
    assert net.gru_w_hh.grad.abs().sum() > 0 and net.actor.weight.grad.abs().sum() > 0
