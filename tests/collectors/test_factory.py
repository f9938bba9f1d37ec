"""The collector factory builds the TorchRL collector each kind names, and rejects bad kinds."""

import functools

import pytest
from torchrl.collectors import Collector, MultiSyncCollector

from ltl_torchrl.collectors import CollectorConfig, make_collector
from ltl_torchrl.envs import CraftEnv


def _env():
    return CraftEnv(batch_size=[4], seed=0)


def test_single_collector_yields_batches_of_the_configured_size():
    cfg = CollectorConfig(kind="single", frames_per_batch=32, total_frames=64)
    collector = make_collector(cfg, _env, None)
    assert isinstance(collector, Collector)
    batches = [b for b in collector]
    collector.shutdown()
    assert len(batches) == 2 and all(b.numel() == 32 for b in batches)
    assert batches[0]["window"].shape[-3:] == (8, 5, 5)


def test_multisync_collector_with_two_workers():
    cfg = CollectorConfig(kind="multisync", frames_per_batch=64, total_frames=128, num_workers=2)
    collector = make_collector(cfg, functools.partial(CraftEnv, batch_size=[4], seed=1), None)
    assert isinstance(collector, MultiSyncCollector)
    sizes = [b.numel() for b in collector]
    collector.shutdown()
    assert sum(sizes) == 128


@pytest.mark.parametrize(
    "cfg, message",
    [
        (CollectorConfig(kind="threads"), "collector.kind='threads' is not one of"),
        (CollectorConfig(kind="multisync", num_workers=0), "num_workers must be >= 1"),
    ],
)
def test_bad_configs_fail_with_a_clear_message(cfg, message):
    with pytest.raises(ValueError, match=message):
        make_collector(cfg, _env, None)
