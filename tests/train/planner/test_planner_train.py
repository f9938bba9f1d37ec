"""Planner A2C training: it learns an easy task, resumes exactly where it stopped (also after a
SIGKILL), refuses a checkpoint of another architecture, and runs with two collector workers."""

import os
import signal
import subprocess
import sys
import time
from pathlib import Path

import pytest
import torch
from tensordict import TensorDict

from ltl_torchrl.losses.imitation import length_batches
from ltl_torchrl.ltl import parse
from ltl_torchrl.models import CompositionalPlanner
from ltl_torchrl.train.checkpoint import CheckpointError, load_checkpoint
from ltl_torchrl.train.common import ConfigError
from ltl_torchrl.train.planner.imitation import imitation_buffer, minibatch_buffer
from ltl_torchrl.train.planner.pretrain import Config, run
from ltl_torchrl.train.planner.utils import (
    EnvConfig,
    EvalItem,
    TrainingFormulas,
    draw_feasible_maps,
    is_heldout,
    run_episodes,
    uniform_policy,
)
from ltl_torchrl.trainer.__main__ import USER_ERRORS

REPO = Path(__file__).resolve().parents[3]


def tiny(root, name="tiny", iterations=2, n_envs=4, steps=4, **overrides) -> Config:
    """A few-second config: one formula, tiny batches, no held-out sets, CSV logging only."""
    cfg = Config()
    cfg.env.formulas = ["F apple"]
    cfg.env.n_envs = n_envs
    cfg.env.max_nodes = 8
    cfg.collector.frames_per_batch = n_envs * steps
    cfg.train.total_frames = n_envs * steps * iterations
    cfg.eval.per_class = cfg.eval.general = cfg.eval.interval = 0
    cfg.logger.wandb = False
    cfg.run.root, cfg.run.name, cfg.run.checkpoint_interval = str(root), name, 1
    for key, value in overrides.items():
        group, field = key.split(".")
        setattr(getattr(cfg, group), field, value)
    return cfg


def test_training_learns_an_easy_task_a_random_policy_does_not_solve(tmp_path):
    """``F tree`` (stand next to the tree) within a 5-step horizon: after 150 small A2C
    iterations (24k frames) the greedy planner succeeds on 64 fixed feasible maps far more
    often than the uniform random policy and than the untrained planner."""
    horizon = 5
    maps = draw_feasible_maps([parse("F tree")] * 64, torch.Generator().manual_seed(1),
                              horizon=horizon)
    items = [EvalItem("F tree", "guarantee", m) for m, _ in filter(None, maps)]
    cfg = tiny(tmp_path, iterations=150, n_envs=32, steps=5, **{
        "env.formulas": ["F tree"], "env.horizon": horizon, "optim.name": "adam",
        "optim.lr": 5e-3, "loss.entropy_coeff": 0.1, "loss.normalize_advantage": True,
        "loss.bptt": False, "train.minibatches": 2, "run.checkpoint_interval": 1000})
    torch.manual_seed(0)
    summary = run(cfg)
    assert summary["iteration"] == 150

    def success(net, greedy=True):
        return sum(run_episodes(net, items, greedy=greedy, horizon=horizon)[0]) / len(items)

    trained = CompositionalPlanner()
    trained.load_state_dict(load_checkpoint(tmp_path / "tiny" / "checkpoint.pt")["state_dict"])
    torch.manual_seed(0)
    rates = {"trained": success(trained), "untrained": success(CompositionalPlanner()),
             "random": success(uniform_policy(trained.config), greedy=False)}
    assert rates["random"] < 0.3 and rates["untrained"] < 0.3, rates
    assert rates["trained"] >= 0.4 and rates["trained"] > rates["random"] + 0.15, rates


def test_resume_continues_counters_weights_and_logs(tmp_path):
    first = run(tiny(tmp_path, iterations=3))
    ckpt = load_checkpoint(tmp_path / "tiny" / "checkpoint.pt", kind="planner")
    assert first["iteration"] == 3 and ckpt["progress"]["iteration"] == 3
    assert ckpt["progress"]["frames"] == 3 * 16
    steps_before = ckpt["optimizer"]["state"][0]["step"]
    second = run(tiny(tmp_path, iterations=6))  # the same run, a larger budget
    ckpt2 = load_checkpoint(tmp_path / "tiny" / "checkpoint.pt", kind="planner")
    assert second["iteration"] == 6 and second["frames"] == 6 * 16
    assert ckpt2["optimizer"]["state"][0]["step"] == steps_before + 3  # the optimizer resumed
    assert ckpt2["progress"]["elapsed"] >= ckpt["progress"]["elapsed"]
    csv = tmp_path / "tiny" / "csv" / "tiny" / "scalars" / "train" / "iteration.csv"
    logged = [float(line.split(",")[1]) for line in csv.read_text().split()]
    assert logged == [1, 2, 3, 4, 5, 6]
    # a finished run started again does not train further
    assert run(tiny(tmp_path, iterations=6))["iteration"] == 6


def test_resume_false_starts_over(tmp_path):
    run(tiny(tmp_path, iterations=2))
    again = run(tiny(tmp_path, iterations=1, **{"run.resume": False}))
    assert again["iteration"] == 1


def test_checkpoint_of_another_architecture_fails_clearly(tmp_path):
    run(tiny(tmp_path, iterations=1, **{"model.rnn_hidden": 16}))
    with pytest.raises(CheckpointError, match="another architecture.*rnn_hidden") as err:
        run(tiny(tmp_path, iterations=2, **{"model.rnn_hidden": 32}))
    assert len(str(err.value).splitlines()) == 1
    assert CheckpointError in USER_ERRORS  # the CLI prints it as one `error:` line, exit 2


def test_imitation_epochs_run_first_resume_and_reuse_the_cached_demos(tmp_path):
    """Behaviour cloning before A2C: its epochs are counted in the checkpoint, a restart with
    more epochs continues from there on the cached oracle demonstrations, and the dashboards
    log one ``imitation/`` row per epoch."""
    bc = {"imitation.demos": 24, "imitation.batch_size": 8}
    first = run(tiny(tmp_path, iterations=1, **bc, **{"imitation.epochs": 1}))
    ckpt = load_checkpoint(tmp_path / "tiny" / "checkpoint.pt", kind="planner")
    assert ckpt["progress"]["imitation_epoch"] == 1 and first["iteration"] == 1
    demos = tmp_path / "tiny" / "demos.pt"
    stamp = demos.stat().st_mtime_ns
    assert load_checkpoint(demos, kind="planner_demos")["demos"].shape == (24,)
    run(tiny(tmp_path, iterations=2, **bc, **{"imitation.epochs": 3}))
    ckpt = load_checkpoint(tmp_path / "tiny" / "checkpoint.pt", kind="planner")
    assert ckpt["progress"]["imitation_epoch"] == 3 and ckpt["progress"]["iteration"] == 2
    assert demos.stat().st_mtime_ns == stamp  # not made again
    assert [s for s, _ in _scalars(tmp_path, "tiny", "imitation/loss_imitation")] == [1, 2, 3]
    nll = [v for _, v in _scalars(tmp_path, "tiny", "imitation/loss_imitation")]
    assert nll[-1] < nll[0]  # three epochs on 24 demonstrations fit them better


def test_imitation_epochs_draw_the_length_batches_of_the_seeded_generator():
    """An imitation epoch (one iteration of ``imitation_buffer``) is ``length_batches`` of the
    epoch's generator: every row once, in the same batches as without the buffer, and a new
    draw each epoch."""
    gen = torch.Generator().manual_seed(0)
    data = TensorDict({"length": torch.randint(1, 21, (50,), generator=gen),
                       "row": torch.arange(50)}, [50])
    buffer = imitation_buffer(data, 8)
    epochs = []
    for seed in (3, 4, 3):
        buffer.set_rng(torch.Generator().manual_seed(seed))
        epochs.append([batch["row"].tolist() for batch in buffer])
        expected = length_batches(data["length"], 8, torch.Generator().manual_seed(seed))
        assert epochs[-1] == [rows.tolist() for rows in expected]
        assert sorted(sum(epochs[-1], [])) == list(range(50))
    assert epochs[0] != epochs[1] and epochs[0] == epochs[2]


def test_rl_minibatches_come_from_a_seeded_replay_buffer_without_replacement():
    """An RL update's minibatches (``minibatch_buffer``): each pass over the buffer is
    ``minibatches`` batches that hold every row once, in an order fixed by the seed, and
    torch's RNG is left alone."""
    data = TensorDict({"row": torch.arange(10)}, [10])
    torch.manual_seed(5)
    before = torch.get_rng_state()
    orders = []
    for seed in (1, 2, 1):
        buffer = minibatch_buffer(data, 4, seed)
        passes = [[batch["row"].tolist() for batch in buffer] for _ in range(2)]
        for batches in passes:
            assert [len(b) for b in batches] == [3, 3, 3, 1]
            assert sorted(sum(batches, [])) == list(range(10))
        assert passes[0] != passes[1]
        orders.append(passes[0])
    assert orders[0] != orders[1] and orders[0] == orders[2]
    assert torch.equal(torch.get_rng_state(), before)


def test_a_planner_with_memory_trains_by_imitation_and_a2c(tmp_path):
    """``model.memory_hidden``: the env observes the memory, the imitation epochs (replayed
    observations) fit the demonstrations better and train the memory encoder, A2C collects
    with it, and the checkpoint is refused by a planner without memory."""
    cfg = tiny(tmp_path, iterations=2, **{"model.memory_hidden": 8, "imitation.demos": 24,
                                          "imitation.batch_size": 8, "imitation.epochs": 3})
    torch.manual_seed(0)
    start = _initial_weights(cfg)["memory_encoder.weight"]
    assert run(cfg)["iteration"] == 2
    ckpt = load_checkpoint(tmp_path / "tiny" / "checkpoint.pt", kind="planner")
    trained = CompositionalPlanner(memory_hidden=8)
    trained.load_state_dict(ckpt["state_dict"])
    assert not torch.allclose(trained.memory_encoder.weight, start)
    nll = [v for _, v in _scalars(tmp_path, "tiny", "imitation/loss_imitation")]
    assert nll[-1] < nll[0]
    with pytest.raises(CheckpointError, match="memory_hidden: stored 8"):
        run(tiny(tmp_path, iterations=3))


def test_dagger_rounds_label_the_planners_executions_and_resume(tmp_path):
    """After one behaviour-cloning epoch, each DAgger round executes the planner on demo tasks,
    stores the oracle-labelled executions in ``dagger.pt`` and trains on demos + all rounds; a
    restart with more rounds keeps the earlier rounds' rows and adds new ones."""
    bc = {"imitation.demos": 16, "imitation.batch_size": 8, "imitation.epochs": 1,
          "dagger.episodes": 12, "train.total_frames": 0}
    run(tiny(tmp_path, **bc, **{"dagger.rounds": 1}))
    path = tmp_path / "tiny" / "dagger.pt"
    rows = load_checkpoint(path, kind="planner_dagger")["rows"]
    assert rows.shape == (12,) and (rows["round"] == 0).all()
    assert (rows["distance"] > 0).any() and (rows["length"] >= 1).all()
    labelled = rows["distance"] > 0
    assert (rows["optimal"].any(-1) == labelled).all()  # a label wherever a distance is
    run(tiny(tmp_path, **bc, **{"dagger.rounds": 2, "dagger.greedy": True}))
    again = load_checkpoint(path, kind="planner_dagger")["rows"]
    assert again["round"].tolist() == [0] * 12 + [1] * 12
    assert (again[:12]["action"] == rows["action"]).all()  # round 0 kept as it was
    ckpt = load_checkpoint(tmp_path / "tiny" / "checkpoint.pt", kind="planner")
    assert ckpt["progress"]["imitation_epoch"] == 3
    assert [v for _, v in _scalars(tmp_path, "tiny", "imitation/dagger_rows")] == [0, 12, 24]
    assert [v for _, v in _scalars(tmp_path, "tiny", "imitation/rows")] == [16, 28, 40]


def test_dagger_with_the_window_expert_and_without_the_demos(tmp_path, monkeypatch):
    """``dagger.expert=belief`` labels the executions with the window-limited expert (a label
    wherever it has a continuation); ``dagger.demos=false`` trains on those rows only."""
    from ltl_torchrl.train.planner import utils as planner_utils

    calls = []
    real = planner_utils.belief_actions
    monkeypatch.setattr(planner_utils, "belief_actions",
                        lambda *a, **k: calls.append(a[4]) or real(*a, **k))
    run(tiny(tmp_path, **{"imitation.demos": 16, "imitation.batch_size": 8,
                          "imitation.epochs": 1, "dagger.episodes": 12, "dagger.rounds": 1,
                          "dagger.expert": "belief", "dagger.samples": 2, "dagger.demos": False,
                          "train.total_frames": 0}))
    rows = load_checkpoint(tmp_path / "tiny" / "dagger.pt", kind="planner_dagger")["rows"]
    labelled = rows["distance"] > 0
    assert labelled.any() and (rows["optimal"].any(-1) == labelled).all()
    assert [v for _, v in _scalars(tmp_path, "tiny", "imitation/rows")] == [16, 12]
    assert calls == [2]  # the window expert labelled them, with dagger.samples maps


def test_demonstrations_relabelled_by_the_expert_resume_chunk_by_chunk(tmp_path, monkeypatch):
    """``imitation.labels=expert``: the oracle's trajectories keep their actions and get the
    expert's labels (``expert_labels``), cached chunk by chunk, so an interrupted labelling
    resumes at its first missing chunk and ends with the labels of an uninterrupted one."""
    from ltl_torchrl.train.planner import imitation as planner_mod
    from ltl_torchrl.train.planner.imitation import oracle_demos, relabelled_demos

    cfg = tiny(tmp_path, **{"imitation.demos": 20, "imitation.batch_size": 8,
                            "imitation.epochs": 1, "imitation.labels": "expert",
                            "dagger.expert": "belief", "dagger.samples": 2,
                            "train.total_frames": 0})
    run(cfg)  # trains on the relabelled demonstrations
    directory = tmp_path / "tiny"
    demos = oracle_demos(cfg, directory)
    whole = relabelled_demos(cfg, demos, directory)  # the run's cache: nothing to label
    assert torch.equal(whole["action"], demos["action"])
    assert torch.equal(whole["length"], demos["length"])
    labelled = whole["distance"] > 0
    assert labelled.any() and (whole["optimal"].any(-1) == labelled).all()

    real, calls = planner_mod.expert_labels, []

    def flaky(rows, *args, **kwargs):
        calls.append(len(rows))
        if len(calls) == 2:
            raise KeyboardInterrupt  # killed while labelling the second chunk
        return real(rows, *args, **kwargs)

    monkeypatch.setattr(planner_mod, "expert_labels", flaky)
    for name in ("resumed", "once"):
        (tmp_path / name).mkdir()
    with pytest.raises(KeyboardInterrupt):
        relabelled_demos(cfg, demos, tmp_path / "resumed", chunk=8)
    resumed = relabelled_demos(cfg, demos, tmp_path / "resumed", chunk=8)
    assert calls == [8, 8, 8, 4]  # chunk 2 again, then chunk 3; chunk 1 came from the cache
    once = relabelled_demos(cfg, demos, tmp_path / "once", chunk=8)
    assert torch.equal(resumed["optimal"], once["optimal"])
    assert torch.equal(resumed["distance"], once["distance"])
    with pytest.raises(ConfigError, match="imitation.labels"):
        run(tiny(tmp_path, "bad", **{"imitation.labels": "oracle"}))


def test_dagger_init_starts_the_aggregate_with_another_runs_rows(tmp_path):
    """``dagger.init`` adds another run's labelled executions to behaviour cloning (as round
    -1, kept by later rounds), for a student of another width; rows of another tree size or
    a missing file are one ConfigError naming the setting."""
    bc = {"imitation.demos": 16, "imitation.batch_size": 8, "imitation.epochs": 1,
          "dagger.episodes": 12, "train.total_frames": 0}
    run(tiny(tmp_path, "teacher", **bc, **{"dagger.rounds": 1}))
    init = str(tmp_path / "teacher" / "dagger.pt")
    run(tiny(tmp_path, "wide", **bc, **{"dagger.rounds": 1, "dagger.init": init,
                                        "model.rnn_hidden": 96}))
    rows = load_checkpoint(tmp_path / "wide" / "dagger.pt", kind="planner_dagger")["rows"]
    assert rows["round"].tolist() == [-1] * 12 + [0] * 12
    assert [v for _, v in _scalars(tmp_path, "wide", "imitation/rows")] == [28, 40]
    with pytest.raises(ConfigError, match="env.max_nodes differs"):
        run(tiny(tmp_path, "other", **bc, **{"dagger.init": init, "env.max_nodes": 16}))
    with pytest.raises(ConfigError, match="dagger.init=.*no such file"):
        run(tiny(tmp_path, "none", **bc, **{"dagger.init": str(tmp_path / "nope.pt")}))


def test_model_init_starts_from_another_runs_planner_file(tmp_path):
    """``model.init`` loads a released planner file's weights before training (a run with
    nothing to train exports them unchanged; without it the weights are fresh); a missing file
    or one of other sizes is one ConfigError naming the setting."""
    from ltl_torchrl.models.planner_checkpoint import load_planner

    idle = {"train.total_frames": 0}
    teacher = str(tmp_path / "teacher.pt")
    run(tiny(tmp_path, "teacher", **{"run.export": teacher}))  # 2 A2C iterations
    run(tiny(tmp_path, "copy", **idle, **{"model.init": teacher,
                                          "run.export": str(tmp_path / "copy.pt")}))
    run(tiny(tmp_path, "fresh", **idle, **{"run.export": str(tmp_path / "fresh.pt")}))
    weights = {name: torch.cat([p.flatten() for p in load_planner(tmp_path / f"{name}.pt")
                                .parameters()]) for name in ("teacher", "copy", "fresh")}
    assert torch.equal(weights["copy"], weights["teacher"])
    assert not torch.equal(weights["fresh"], weights["teacher"])
    with pytest.raises(ConfigError, match="model.init=.*set model"):
        run(tiny(tmp_path, "wider", **idle, **{"model.init": teacher, "model.rnn_hidden": 96}))
    with pytest.raises(ConfigError, match="model.init=.*no such file"):
        run(tiny(tmp_path, "none", **idle, **{"model.init": str(tmp_path / "nope.pt")}))


def test_the_behaviour_cloning_term_holds_rl_to_the_oracle(tmp_path):
    """``train.bc_coeff``: RL from an imitation-trained planner with an entropy bonus that drags
    the policy to uniform forgets the oracle's actions (their NLL on the demonstrations rises);
    the same RL with the replay-buffer behaviour-cloning term keeps them (the NLL falls)."""
    from ltl_torchrl.losses.imitation import PlannerImitation
    from ltl_torchrl.models.planner_checkpoint import load_planner
    from ltl_torchrl.train.planner.imitation import oracle_demos

    demos = {"imitation.demos": 64, "imitation.batch_size": 16}
    base = str(tmp_path / "base.pt")
    cfg = tiny(tmp_path, "base", **demos, **{"imitation.epochs": 8, "imitation.lr": 3e-3,
                                             "train.total_frames": 0, "run.export": base})
    run(cfg)
    oracle = oracle_demos(cfg, tmp_path / "base")

    def nll(name: str) -> float:
        with torch.no_grad():
            net = load_planner(tmp_path / f"{name}.pt")
            return float(PlannerImitation(net)(oracle)["loss_imitation"])
    after = {}
    for bc in (0.0, 5.0):
        cfg = tiny(tmp_path, f"rl{bc}", iterations=20, n_envs=8, steps=8, **demos, **{
            "model.init": base, "loss.entropy_coeff": 1.0, "optim.name": "adam",
            "optim.lr": 3e-3, "train.bc_coeff": bc, "run.export": str(tmp_path / f"rl{bc}.pt")})
        run(cfg)
        after[bc] = nll(f"rl{bc}")
    start = nll("base")
    assert after[0.0] > start + 0.2 and after[5.0] < start, (start, after)
    assert list((tmp_path / "rl5.0" / "csv").rglob("loss_bc.csv")), "train/loss_bc is logged"
    with pytest.raises(ConfigError, match="train.bc_coeff"):
        run(tiny(tmp_path, "bad", **{"train.bc_coeff": 1.0, "imitation.demos": 0}))


def test_export_over_a_planner_of_other_settings_is_refused_before_training(tmp_path):
    """An experiment that forgets ``run.export=`` must not overwrite a released planner: a
    run whose settings differ from those recorded beside the file stops before its run
    directory exists, naming them; the same recipe rewrites it; an unreadable record is one
    clear error too."""
    path = str(tmp_path / "released.pt")
    run(tiny(tmp_path, "first", **{"run.export": path}))
    with pytest.raises(ConfigError, match=r"released.pt holds .*\(model.rnn_hidden\)"):
        run(tiny(tmp_path, "experiment", **{"run.export": path, "model.rnn_hidden": 96}))
    assert not (tmp_path / "experiment").exists()
    run(tiny(tmp_path, "again", **{"run.export": path}))  # another name, the same recipe
    assert load_checkpoint(Path(path), kind="planner_export")["config"]["run"]["name"] == "again"
    Path(path).with_suffix(".json").write_text("{not json")
    with pytest.raises(ConfigError, match="released.json is not an export's record"):
        run(tiny(tmp_path, "broken", **{"run.export": path}))


def test_bad_configs_fail_before_training(tmp_path):
    with pytest.raises(ConfigError, match="imitation.epochs"):
        run(tiny(tmp_path, **{"imitation.epochs": -1}))
    with pytest.raises(ConfigError, match="dagger.rounds"):
        run(tiny(tmp_path, **{"dagger.rounds": 1, "dagger.episodes": 0}))
    with pytest.raises(ConfigError, match="dagger.expert"):
        run(tiny(tmp_path, **{"dagger.expert": "human"}))
    with pytest.raises(ConfigError, match="multiple of"):
        run(tiny(tmp_path, **{"collector.frames_per_batch": 15}))
    with pytest.raises(ConfigError, match="on-policy"):
        run(tiny(tmp_path, **{"collector.kind": "multiasync"}))
    with pytest.raises(ConfigError, match="use loss.kind=a2c"):
        run(tiny(tmp_path, **{"loss.kind": "ppo", "collector.kind": "distributed",
                              "collector.launcher": "submitit_delayed",
                              "collector.tcp_port": 29511}))


def test_training_sampler_never_draws_a_heldout_formula():
    import random

    sampler = TrainingFormulas(EnvConfig(heldout_fraction=0.3, feasible_only=False))
    rng = random.Random(0)
    draws = [sampler(rng) for _ in range(300)]
    assert not any(is_heldout(f, 0.3) for f in draws)
    assert len({str(f) for f in draws}) > 100
    plain = [sampler.draw(rng) for _ in range(300)]
    assert 0.15 < sum(is_heldout(f, 0.3) for f in plain) / 300 < 0.45  # the partition is real


def test_feasible_only_sampler_is_picklable_and_keeps_solvable_formulas():
    import pickle
    import random

    from ltl_torchrl.data.oracle import solve_batch
    from ltl_torchrl.ltl import ground

    sampler = pickle.loads(pickle.dumps(TrainingFormulas(EnvConfig(p_general=1.0))))
    sampler.pool = 32
    rng = random.Random(0)
    kept = [sampler(rng) for _ in range(8)]
    assert not any(is_heldout(f, 0.1) for f in kept)
    # every kept formula has a demonstration on some map (here: re-found by the oracle)
    found = draw_feasible_maps(kept, torch.Generator().manual_seed(0), candidates=16)
    assert sum(x is not None for x in found) >= 6
    m, actions = next(x for x in found if x is not None)
    sol = solve_batch([ground(kept[found.index((m, actions))])], [m])[0]
    assert sol is not None and len(sol.actions) == len(actions)


def test_heldout_sets_are_heldout_feasible_and_deterministic():
    from ltl_torchrl.data.replay import replay_actions
    from ltl_torchrl.ltl import accepts, ground
    from ltl_torchrl.train.planner.utils import make_heldout_sets

    cfg = EnvConfig(heldout_fraction=0.2)
    items = make_heldout_sets(cfg, per_class=3, general=4, seed=7)
    assert items == make_heldout_sets(cfg, per_class=3, general=4, seed=7)
    counts = {c: sum(it.cls == c for it in items) for c in {it.cls for it in items}}
    assert counts["general"] == 4 and counts["guarantee"] == 3
    for it in items:
        f = parse(it.formula)
        assert is_heldout(f, 0.2) and it.actions
        trace = replay_actions(it.map, list(it.actions))
        assert accepts(ground(f), trace) and not accepts(ground(f), trace[:1])


def test_construction_weights_draw_and_hold_out_the_constructions():
    """``env.class_weights`` may name the everyday constructions; their held-out sets come
    after the others, which stay as they were."""
    import random

    from ltl_torchrl.ltl import construction
    from ltl_torchrl.train.planner.utils import TrainingFormulas, make_heldout_sets

    cfg = EnvConfig(class_weights={"sequence": 1.0, "until": 1.0, "avoid": 1.0}, p_general=0.0,
                    feasible_only=False)
    drawn = [construction(TrainingFormulas(cfg)(random.Random(i))) for i in range(40)]
    assert set(drawn) == {"sequence", "until", "avoid"}
    base = EnvConfig(heldout_fraction=0.2)
    plain = make_heldout_sets(base, per_class=2, general=2, seed=7)
    more = make_heldout_sets(base, per_class=2, general=2, seed=7, constructions=3)
    assert more[:len(plain)] == plain
    extra = more[len(plain):]
    assert [it.cls for it in extra] == ["sequence"] * 3 + ["until"] * 3 + ["avoid"] * 3
    assert all(construction(parse(it.formula)) == it.cls for it in extra)


def test_multisync_collector_with_two_workers(tmp_path):
    cfg = tiny(tmp_path, iterations=2, **{"collector.kind": "multisync",
                                           "collector.num_workers": 2})
    cfg.collector.frames_per_batch = 2 * 4 * 4  # two workers x 4 envs x 4 steps
    cfg.train.total_frames = 2 * 32
    summary = run(cfg)
    assert summary["iteration"] == 2 and summary["frames"] == 2 * 32


def _command(root: Path, iterations: int) -> list[str]:
    n, t = 4, 4
    return [
        sys.executable, "-m", "ltl_torchrl.trainer", "--config-name", "planner",
        f"run.root={root}", "run.name=killed", "run.checkpoint_interval=1", "run.export=",
        "env.formulas=[F apple]", f"env.n_envs={n}", "env.max_nodes=8",
        f"collector.frames_per_batch={n * t}", f"train.total_frames={n * t * iterations}",
        "train.minibatches=1", "train.max_minutes=null", "imitation.epochs=0", "dagger.rounds=0",
        "eval.per_class=0", "eval.general=0", "eval.interval=0", "logger.wandb=false",
    ]


def test_sigkill_mid_run_then_the_same_command_continues(tmp_path):
    env = {**os.environ, "OMP_NUM_THREADS": "1"}
    iterations = 30
    cmd = _command(tmp_path, iterations)
    ckpt = tmp_path / "killed" / "checkpoint.pt"
    proc = subprocess.Popen(cmd, cwd=REPO, env=env, stdout=subprocess.PIPE,
                            stderr=subprocess.STDOUT, text=True)
    try:
        deadline = time.time() + 120
        reached = 0
        while time.time() < deadline and reached < 3:
            time.sleep(0.2)
            if ckpt.is_file():
                reached = load_checkpoint(ckpt)["progress"]["iteration"]  # atomic: never torn
            assert proc.poll() is None, proc.stdout.read()[-2000:]
        assert reached >= 3, "the run made no checkpoint in time"
    finally:
        proc.send_signal(signal.SIGKILL)
        proc.wait()
    killed_at = load_checkpoint(ckpt)["progress"]["iteration"]
    assert 3 <= killed_at < iterations
    out = subprocess.run(cmd, cwd=REPO, env=env, capture_output=True, text=True, timeout=180)
    assert out.returncode == 0, out.stderr[-2000:]
    assert f"resumed from {ckpt} at iteration {killed_at}" in out.stdout
    assert f"[planner] it {killed_at + 1} " in out.stdout
    assert f"[planner] it {killed_at} " not in out.stdout
    assert load_checkpoint(ckpt)["progress"]["iteration"] == iterations


def _scalars(root: Path, name: str, metric: str) -> list[tuple[int, float]]:
    """``(frames, value)`` rows of one CSV dashboard series of run ``name``."""
    path = root / name / "csv" / name / "scalars" / f"{metric}.csv"
    return [(int(s), float(v)) for s, v in (line.split(",") for line in path.read_text().split())]


def _initial_weights(cfg: Config) -> dict[str, torch.Tensor]:
    """The planner ``run(cfg)`` starts from (seeded by ``setup`` before it is built)."""
    from ltl_torchrl.train.common import setup
    from ltl_torchrl.train.planner.utils import make_actor_critic

    setup(cfg.seed, cfg.threads)
    net = make_actor_critic(cfg.model.planner(), cfg.env.max_nodes).trunk.net
    return {k: v.clone() for k, v in net.state_dict().items() if torch.is_tensor(v)}


@pytest.mark.slow
def test_distributed_collector_with_two_workers_on_loopback(tmp_path):
    """collector.kind=distributed: torchrl's DistributedCollector, gloo over 127.0.0.1, two
    worker processes started by the "mp" launcher; batches of the configured size arrive, the
    frames are counted, the losses are finite and logged, and the weights move."""
    import math

    iterations, batch = 3, 2 * 4 * 4  # two workers x 4 envs x 4 steps
    cfg = tiny(tmp_path, name="dist", iterations=iterations, **{
        "collector.kind": "distributed", "collector.num_workers": 2,
        "collector.frames_per_batch": batch, "train.total_frames": iterations * batch})
    initial = _initial_weights(cfg)
    summary = run(cfg)
    assert summary["iteration"] == iterations and summary["frames"] == iterations * batch
    ckpt = load_checkpoint(tmp_path / "dist" / "checkpoint.pt", kind="planner")
    assert ckpt["progress"]["frames"] == iterations * batch
    steps = [batch * (i + 1) for i in range(iterations)]
    assert _scalars(tmp_path, "dist", "train/iteration") == [
        (s, i + 1) for i, s in enumerate(steps)]
    for key in ("loss_objective", "loss_critic", "loss_entropy", "grad_norm", "reward"):
        rows = _scalars(tmp_path, "dist", f"train/{key}")
        assert [s for s, _ in rows] == steps and all(math.isfinite(v) for _, v in rows), key
    assert max(v for _, v in _scalars(tmp_path, "dist", "train/grad_norm")) > 0
    moved = [k for k, v in initial.items() if not torch.equal(v, ckpt["state_dict"][k])]
    assert len(moved) > len(initial) // 2, moved


def test_same_seed_and_config_give_the_same_first_training_steps(tmp_path):
    """Issue #7: two runs with the same seed and config collect the same frames and make the
    same updates (identical logged losses and rewards, bit-identical weights and optimizer
    state); another seed changes them."""
    def train(name: str, seed: int) -> dict:
        cfg = tiny(tmp_path, name=name, iterations=2, **{"train.minibatches": 2})
        cfg.seed = seed
        run(cfg)
        return load_checkpoint(tmp_path / name / "checkpoint.pt", kind="planner")

    metrics = [f"train/{k}" for k in ("loss_objective", "loss_critic", "loss_entropy",
                                       "grad_norm", "reward")]
    a, b, c = train("a", 0), train("b", 0), train("c", 1)
    for metric in metrics:
        assert _scalars(tmp_path, "a", metric) == _scalars(tmp_path, "b", metric), metric
        assert len(_scalars(tmp_path, "a", metric)) == 2
    assert a["state_dict"].keys() == b["state_dict"].keys()
    assert all(torch.equal(v, b["state_dict"][k]) if torch.is_tensor(v) else v == b["state_dict"][k]
               for k, v in a["state_dict"].items())
    state_a, state_b = a["optimizer"]["state"], b["optimizer"]["state"]
    assert state_a.keys() == state_b.keys() and state_a
    assert all(torch.equal(torch.as_tensor(v), torch.as_tensor(state_b[i][k]))
               for i in state_a for k, v in state_a[i].items())
    assert any(_scalars(tmp_path, "a", m) != _scalars(tmp_path, "c", m) for m in metrics)
    assert not all(torch.equal(v, c["state_dict"][k]) for k, v in a["state_dict"].items()
                   if torch.is_tensor(v))
