"""Weak parser training on worker processes: IML and REINFORCE learn with two local workers
(``multisync``, and ``distributed`` over loopback), the workers build their envs from a
picklable constructor, and they sample with the weights and schedule of the latest update."""

import functools

import pytest
import torch
from _weak_tiny import cfg, write_tiny_commands
from tensordict import TensorDict

from ltl_torchrl.collectors import CollectorConfig, CollectorError, make_collector
from ltl_torchrl.envs.parse_env import FormulaRewards, ParseEnv
from ltl_torchrl.losses import SupervisedLoss
from ltl_torchrl.ltl import parse
from ltl_torchrl.models import Parser, ParserConfig, WordVocab, make_parser_actor
from ltl_torchrl.models.sampling import ScheduledActor
from ltl_torchrl.train.common import ConfigError, validate
from ltl_torchrl.train.parser.config import Config
from ltl_torchrl.train.parser.workers import parse_envs
from ltl_torchrl.trainer.__main__ import run_stage

SMALL = ParserConfig(emb_dim=16, enc_hidden=32, dec_hidden=64, dec_emb=16, attn_dim=32,
                     glove=False, dropout=0.0, max_len=8)


@pytest.fixture(scope="module")
def data_dir(tmp_path_factory):
    return write_tiny_commands(tmp_path_factory.mktemp("weak-workers"))


try:
    import ray  # noqa: F401  (the optional extra: make install-ray)
    HAS_RAY = True
except ImportError:
    HAS_RAY = False


@pytest.mark.parametrize("kind, method", [
    ("multisync", "iml"), ("multisync", "reinforce"), ("distributed", "iml"),
    ("distributed", "reinforce"),
    *(pytest.param("ray", m, marks=pytest.mark.skipif(not HAS_RAY, reason="Ray not installed"))
      for m in ("iml", "reinforce")),
])
def test_weak_training_learns_on_two_workers(data_dir, tmp_path, kind, method):
    result = run_stage("parser", cfg(data_dir, tmp_path, f"{kind}-{method}", method=method,
                                     collector={"kind": kind, "num_workers": 2},
                                     optim={"epochs": 8}))
    execs = [h["val/exec"] for h in result["history"]]
    assert max(execs) >= execs[0] + 0.25, execs
    assert (tmp_path / f"{kind}-{method}.pt").is_file()


@pytest.mark.parametrize("collector, message", [
    ({"kind": "multisync", "num_workers": 3},
     "weak.commands=4 must be a multiple of collector.num_workers=3"),
    ({"kind": "multiasync"}, "stale batches"),
    ({"kind": "distributed", "sync": False}, "stale batches"),
])
def test_bad_worker_settings_fail_before_any_worker_starts(data_dir, tmp_path, collector,
                                                           message):
    with pytest.raises(ConfigError, match=message):
        run_stage("parser", cfg(data_dir, tmp_path, "bad", collector=collector))


def test_a_worker_that_fails_to_start_is_one_collector_error():
    parser = Parser(WordVocab.build(["get the apple"]), SMALL)
    broken = functools.partial(ParseEnv, [[]], FormulaRewards([[[set()]]]))  # no token ids
    sampler = ScheduledActor(make_parser_actor(parser, max_len=8, return_log_prob=False))
    with pytest.raises(CollectorError, match=r"a worker failed to start: ValueError: every "
                                             r"command needs at least one token id"):
        make_collector(CollectorConfig(kind="multisync", num_workers=2, frames_per_batch=8),
                       [broken, broken], sampler)


def test_each_worker_explores_its_share_of_the_commands(data_dir, tmp_path):
    config = validate(cfg(data_dir, tmp_path, "shares", collector={"kind": "multisync",
                                                                   "num_workers": 2}),
                      Config, "parser")
    tokens = [[5, 2]] * 7
    rewards = FormulaRewards([[[set()]]] * 7)
    local = ParseEnv(tokens, rewards, batch_size=[4, 16], seed=0)
    envs = [fn() for fn in parse_envs(config, local, tokens, rewards)]
    assert [e.batch_size for e in envs] == [torch.Size([2, 16])] * 2  # weak.commands=4 / 2
    shares = [set(e.pool.tolist()) for e in envs]
    assert shares == [{0, 2, 4, 6}, {1, 3, 5}]  # disjoint, together every command
    assert set(envs[0].draw_commands(4).tolist()) == shares[0]  # a pass covers the share
    single = validate(cfg(data_dir, tmp_path, "one"), Config, "parser")
    assert parse_envs(single, local, tokens, rewards) is local


def _train_towards(parser: Parser, formula: str, steps: int = 60) -> None:
    """Supervised steps that make ``formula`` the parser's likely parse of its sentence."""
    tokens, length = parser.tokenize(["get the apple"])
    target = torch.tensor([parser.formulas.encode(parse(formula))])
    loss = SupervisedLoss(parser)
    optim = torch.optim.Adam(parser.parameters(), lr=1e-2)
    for _ in range(steps):
        optim.zero_grad()
        loss(TensorDict(tokens=tokens, length=length, target=target, batch_size=[1])
             )["loss_parser"].backward()
        optim.step()


@pytest.mark.parametrize("kind", ["multisync", "distributed"])
def test_workers_sample_with_the_updated_weights_and_schedule(kind):
    parser = Parser(WordVocab.build(["get the apple"]), SMALL)
    sentence = parser.words.encode("get the apple")
    rewards = FormulaRewards([[[set(), {"apple", "closer_apple"}]]] * 4)
    envs = [functools.partial(ParseEnv, [sentence] * 4, rewards, vocab=parser.formulas,
                              max_len=8, batch_size=[2, 8], seed=i, commands=[i, i + 2])
            for i in range(2)]
    sampler = ScheduledActor(make_parser_actor(parser, max_len=8, return_log_prob=False),
                             epsilon=0.0, budget=8)
    collector = make_collector(CollectorConfig(kind=kind, num_workers=2, frames_per_batch=32),
                               envs, sampler)
    for t in [*sampler.parameters(), *sampler.buffers()]:  # as on other machines: workers
        t.data = t.data.clone()  # see only what update_policy_weights_ sends, not our memory
    target = parser.formulas.encode(parse("F apple"))
    share = []
    try:
        for i, batch in enumerate(collector):
            action = batch["action"].reshape(-1, batch["action"].shape[-1])
            share.append(float((action[:, : len(target)] == torch.tensor(target)).all(-1)
                               .float().mean()))
            if i == 0:
                assert sorted(set(batch["command"].reshape(-1).tolist())) == [0, 1, 2, 3]
                _train_towards(parser, "F apple")
                collector.update_policy_weights_()
            if i == 1:  # a budget of one token: only atoms
                sampler.set_schedule(epsilon=0.0, budget=1)
                collector.update_policy_weights_()
            if i == 2:
                lengths = (action != 0).sum(-1)
                break
    finally:
        collector.shutdown()
    assert share[0] < 0.5 and share[1] > 0.9, share
    assert (lengths == 2).all(), lengths  # one atom, then EOS


def test_ray_without_ray_is_one_clear_error(monkeypatch):
    import builtins
    real = builtins.__import__

    def no_ray(name, *args, **kwargs):
        if name == "ray" or name.startswith("ray."):
            raise ImportError("No module named 'ray'")
        return real(name, *args, **kwargs)

    monkeypatch.setattr(builtins, "__import__", no_ray)
    with pytest.raises(CollectorError, match="make install-ray"):
        make_collector(CollectorConfig(kind="ray"), lambda: None, None)
