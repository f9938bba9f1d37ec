"""Weak supervision end to end on a tiny dataset: IML and REINFORCE raise validation Exec
from the committed planner's reward alone, training never reads a gold formula, runs resume,
and bad settings fail at start with one clear message."""

import json

import pytest
import torch
from _weak_tiny import TINY_COMMANDS, cfg, write_joined_commands, write_tiny_commands

from ltl_torchrl.data import generate, write_commands
from ltl_torchrl.ltl.symbols import BASE_ATOMS
from ltl_torchrl.models import load_parser
from ltl_torchrl.train.common import ConfigError, run_tag
from ltl_torchrl.train.parser.weak import schedule, without_formulas
from ltl_torchrl.trainer.__main__ import run_stage

N = TINY_COMMANDS


@pytest.fixture(scope="module")
def data_dir(tmp_path_factory):
    """N guarantee/safety-sized commands, 2 demos each; train = val (can the reward teach?)."""
    return write_tiny_commands(tmp_path_factory.mktemp("weak"))


@pytest.mark.parametrize("method, weak", [
    ("iml", {}), ("reinforce", {}),
    ("iml", {"early_factor": 0.0, "size_decay": 0.97}),  # the reward's factors
    ("iml", {"describe": 1.0, "memory_keep": 8}),  # the memory ranked by the describer
    ("iml", {"describe": 1.0, "memory_keep": 8, "edits": 2}),  # ... and searched around
    ("iml", {"reward": "rational", "early_factor": 0.01, "mine": 8}),  # the rational reward
    ("iml", {"reward": "rational", "early_factor": 0.01, "mine": 8, "lexicon": 1.0,
             "weighting": "best"}),  # ... its ties broken by the words
    ("iml", {"reward": "rational", "early_factor": 0.01, "mine": 8, "lexicon": 1.0,
             "weighting": "best", "named_atoms": True}),  # ... and named atoms (the release)
])
def test_tiny_weak_run_raises_validation_exec(data_dir, tmp_path, method, weak):
    result = run_stage("parser", cfg(data_dir, tmp_path, method, method=method, weak=weak))
    execs = [h["val/exec"] for h in result["history"]]
    assert max(execs) >= 0.75 and max(execs) >= execs[0] + 0.25, execs
    assert result["best"][0] == max(execs)
    assert (tmp_path / f"{method}.pt").is_file()
    rewards = [h["train/reward"] for h in result["history"]]
    assert rewards[-1] > rewards[0], rewards
    if weak.get("describe"):  # the describer learned, and resumes with the ranked memory
        nll = [h["train/describer_nll"] for h in result["history"][1:]]
        assert nll[-1] < nll[0], nll
        state = torch.load(tmp_path / method / "checkpoint.pt", weights_only=False)["state"]
        assert state["describer"] and state["memory"]["keep"] == weak["memory_keep"]
    if weak.get("mine"):  # the mined formulas seeded the memory before the first fit
        first = result["history"][0]
        assert first["train/mined"] > 0 and first["train/mine_added"] > 0, first
    if weak.get("named_atoms"):  # the object words name their atoms; the export keeps them
        names = load_parser(tmp_path / f"{method}.pt").atom_names
        objects = {w: a for w, a in names.items() if w in BASE_ATOMS}  # 12 commands: some noise
        assert len(objects) >= 3 and all(w == a for w, a in objects.items()), names
    if weak.get("lexicon"):  # the lexicon was fitted and ranked the memory every epoch
        assert all(h["train/lexicon_s"] > 0 for h in result["history"]), result["history"]
    if weak.get("edits"):  # the local search found accepted neighbours the memory kept
        added = [h["train/edit_added"] for h in result["history"]]
        assert sum(added) > 0 and all("train/edit_s" in h for h in result["history"]), added


@pytest.fixture(scope="module")
def pairs_dir(tmp_path_factory):
    """Commands whose formula names two objects, train = val: there the planner's reward
    prefers formulas that stop at the first object (``a | b``), the rational one does not."""
    d = tmp_path_factory.mktemp("pairs")
    ds = generate(num_commands=120, demos=2, seed=3)
    commands = sorted((c for split in ds.splits.values() for c in split
                       if len(c.parsed.atoms()) == 2 and c.parsed.size <= 7),
                      key=lambda c: (c.parsed.size, c.id))[:N]
    for split in ("train", "val", "test"):
        write_commands(d / f"{split}.jsonl", commands)
    return d


def test_rational_reward_learns_more_meaning_than_the_planner_reward(pairs_dir, tmp_path):
    """The same IML run with either reward: the rational one ranks the truth first (ties
    included) for more commands of its memory, and its parser is at least as exact."""
    import math

    from ltl_torchrl.data import load_commands
    from ltl_torchrl.ltl import equivalent, parse

    truth = [c.parsed for c in load_commands(pairs_dir / "train.jsonl")]
    weak = {"early_factor": 0.01, "mine": 8, "select": "reward"}
    meant, exact = {}, {}
    for reward in ("planner", "rational"):
        result = run_stage("parser", cfg(pairs_dir, tmp_path, reward, optim={"epochs": 6},
                                         weak={**weak, "reward": reward}))
        exact[reward] = max(h["val/exact"] for h in result["history"])
        memory = torch.load(tmp_path / reward / "checkpoint.pt",
                            weights_only=False)["state"]["memory"]["memory"]
        top = 0
        for c, items in memory.items():
            high = max(e[-1] for e in items)
            top += any(equivalent(parse(e[0]), truth[int(c)]) for e in items
                       if math.isclose(e[-1], high, rel_tol=1e-6))
        meant[reward] = top / len(truth)
    assert meant["rational"] >= meant["planner"] + 0.25, meant
    assert exact["rational"] >= exact["planner"], exact


def _strip(src, dst):
    dst.mkdir()
    for split in ("train", "val", "test"):
        lines = []
        for line in (src / f"{split}.jsonl").read_text().splitlines():
            obj = json.loads(line)
            obj.pop("formula"), obj.pop("class")
            lines.append(json.dumps(obj))
        (dst / f"{split}.jsonl").write_text("\n".join(lines) + "\n")


def test_training_never_reads_the_formula_field(data_dir, tmp_path):
    stripped = tmp_path / "stripped"
    _strip(data_dir, stripped)
    over = dict(optim={"epochs": 2})
    a = run_stage("parser", cfg(data_dir, tmp_path, "with", **over))
    b = run_stage("parser", cfg(stripped, tmp_path, "without", **over))
    for ha, hb in zip(a["history"], b["history"], strict=True):
        for k, v in hb.items():
            if (k.startswith("train/") and not k.endswith("_s")) or k in ("val/exec", "val/reward"):
                assert ha[k] == v, k
    wa = torch.load(tmp_path / "with.pt", weights_only=True)["state_dict"]
    wb = torch.load(tmp_path / "without.pt", weights_only=True)["state_dict"]
    assert all(torch.equal(wa[k], wb[k]) for k in wa)
    assert "val/exact" in a["history"][0] and "val/exact" not in b["history"][0]


def test_without_formulas_drops_formula_and_class(data_dir):
    from ltl_torchrl.data import load_commands

    commands = without_formulas(load_commands(data_dir / "train.jsonl"))
    assert all(c.formula is None and c.cls is None and c.demos for c in commands)


@pytest.fixture(scope="module")
def joined_dir(tmp_path_factory):
    """Train: the tiny commands; val: 16 commands joined from two single-clause ones."""
    from ltl_torchrl.data import load_commands

    d = write_tiny_commands(tmp_path_factory.mktemp("joined"))
    short = [c for c in load_commands(d / "train.jsonl") if c.parsed.op not in ("&", "|")]
    write_joined_commands(d, short, 16)
    return d


def test_recombined_commands_teach_the_joins_of_the_short_ones(joined_dir, tmp_path):
    """The same IML run with and without recombination: only the first reads commands that
    join two training commands, which it never saw joined."""
    weak = {"reward": "rational", "early_factor": 0.01, "mine": 8, "select": "reward"}
    best = {}
    for n in (0, 48):
        result = run_stage("parser", cfg(joined_dir, tmp_path, f"recombine{n}",
                                         weak={**weak, "recombine": n}))
        best[n] = max(h["val/exec"] for h in result["history"])
        if n:
            assert all(h["train/recombined"] > 0 for h in result["history"])
    assert best[48] >= best[0] + 0.25, best


def test_rerun_resumes_with_the_memory(data_dir, tmp_path, capsys):
    first = run_stage("parser", cfg(data_dir, tmp_path, "resume", optim={"epochs": 2}))
    state = torch.load(tmp_path / "resume" / "checkpoint.pt", weights_only=False)["state"]
    assert state["memory"]["memory"], "the IML memory is saved with the checkpoint"
    again = run_stage("parser", cfg(data_dir, tmp_path, "resume", optim={"epochs": 3}))
    assert "resumed" in capsys.readouterr().out
    assert [h["epoch"] for h in again["history"]] == [1, 2, 3]
    assert again["history"][:2] == first["history"]
    minutes = [h["time/train_min"] for h in again["history"]]  # the budget spans restarts
    assert minutes[0] < minutes[1] < minutes[2]


@pytest.mark.parametrize("method, weak", [
    ("iml", {}), ("reinforce", {}),
    ("iml", {"reward": "rational", "mine": 8, "lexicon": 1.0}),  # the lexicon refits on resume
    ("iml", {"reward": "rational", "mine": 8, "lexicon": 1.0, "compose": 1,  # ... skipping the
             "compose_from": 1}),                                           # pairs composed
    ("iml", {"reward": "rational", "mine": 8, "recombine": 16}),  # joins drawn per epoch
])
def test_a_resumed_run_ends_where_an_uninterrupted_one_does(data_dir, tmp_path, method, weak):
    """5 commands a batch over 12: every epoch ends inside a pass over the commands, whose
    place (and the batch the collector holds ready) the checkpoint keeps."""
    over = dict(method=method, weak={"commands": 5, **weak}, optim={"epochs": 3})
    straight = run_stage("parser", cfg(data_dir, tmp_path, "straight", **over))
    run_stage("parser", cfg(data_dir, tmp_path, "killed", **{**over, "optim": {"epochs": 2}}))
    resumed = run_stage("parser", cfg(data_dir, tmp_path, "killed", **over))
    drop = ("time/epoch_s", "time/train_min", "train/explore_s", "train/fit_s",
            "train/mine_s", "train/lexicon_s", "train/compose_s",
            "train/reward_cache")  # timings, and the reward cache's size (not checkpointed)
    assert [{k: v for k, v in h.items() if k not in drop} for h in resumed["history"]] == \
        [{k: v for k, v in h.items() if k not in drop} for h in straight["history"]]
    a, b = (torch.load(tmp_path / f"{n}.pt", weights_only=False)["state_dict"]
            for n in ("straight", "killed"))
    assert all(torch.equal(a[k], b[k]) for k in a)
    if weak.get("compose"):  # the resumed epoch's lexicon skipped what the first two composed
        assert straight["history"][2]["train/composed"] > 0


@pytest.mark.parametrize("over, message", [
    (dict(weak={"reward": "bleu"}), "weak.reward"),
    (dict(weak={"early_factor": -1}), "weak.early_factor"),
    (dict(weak={"size_decay": 1.5}), "weak.size_decay"),
    (dict(weak={"weighting": "softmax"}), "weak.weighting"),
    (dict(weak={"samples": 0}), "weak.samples"),
    (dict(method="reinforce", weak={"samples": 1}), "samples >= 2"),
    (dict(weak={"planner": "/nonexistent/planner.pt"}), "does not exist"),
    (dict(weak={"planner": __file__}), "weak.planner"),
    (dict(weak={"describe": -1.0}), "weak.describe"),
    (dict(method="reinforce", weak={"describe": 1.0}), "needs method=iml"),
    (dict(weak={"memory": 4, "memory_keep": 2}), "weak.memory_keep"),
    (dict(method="reinforce", weak={"edits": 2}), "needs method=iml"),
    (dict(weak={"edits": 2, "wraps": ["H"]}), "weak.wraps"),
    (dict(weak={"edits": -1, "describe": 1.0}), "weak.edits must be"),
    (dict(weak={"reward": "rational", "demo_epsilon": 0.0}), "weak.demo_epsilon"),
    (dict(weak={"reward": "maxent", "maxent_slack": -1}), "weak.maxent_slack"),
    (dict(weak={"select": "exact"}), "weak.select"),
    (dict(weak={"mine": -1}), "weak.mine"),
    (dict(method="reinforce", weak={"mine": 4}), "needs method=iml"),
    (dict(weak={"lexicon": -1.0}), "weak.lexicon"),
    (dict(method="reinforce", weak={"lexicon": 1.0}), "needs method=iml"),
    (dict(weak={"lexicon": 1.0, "describe": 1.0}), "set one to 0"),
    (dict(weak={"mine_constructions": True}), "needs weak.mine > 0"),
    (dict(weak={"beam": -1}), "weak.beam must be"),
    (dict(method="reinforce", weak={"beam": 4}), "needs method=iml"),
    (dict(weak={"rerank": -1}), "weak.rerank must be"),
    (dict(weak={"rerank": 4, "rerank_pool": 0}), "weak.rerank must be"),
    (dict(method="iml", weak={"rerank": 4, "mine": 0}), "needs weak.mine > 0"),
    (dict(weak={"compose": -1}), "weak.compose must be"),
    (dict(weak={"compose": 1, "compose_from": 0}), "weak.compose must be"),
    (dict(method="reinforce", weak={"compose": 1}), "needs method=iml"),
    (dict(method="iml", weak={"compose": 1, "connectives": []}), "weak.connectives must be"),
    (dict(weak={"recombine": -1}), "weak.recombine must be"),
    (dict(method="reinforce", weak={"recombine": 8}), "needs method=iml"),
    (dict(method="iml", weak={"recombine": 8, "connectives": []}), "weak.connectives must be"),
    (dict(model={"embeddings": "minilm", "emb_dim": 384}, collector={"kind": "multisync"}),
     "needs collector.kind=single"),
])
def test_bad_weak_settings_fail_before_training(data_dir, tmp_path, over, message):
    with pytest.raises(ConfigError, match=message):
        run_stage("parser", cfg(data_dir, tmp_path, "bad", **over))


def test_schedules_and_run_names():
    from ltl_torchrl.train.parser.config import Config

    c = Config(method="iml")
    c.optim.epochs, c.model.max_len = 11, 12
    c.weak.epsilon, c.weak.epsilon_final = 0.2, 0.0
    c.weak.budget_start, c.weak.budget_step, c.weak.budget_every = 5, 3, 2
    c.loss.gen_coeff, c.weak.gen_warmup = 0.5, 4
    s = [schedule(c, e) for e in range(11)]
    assert [x["budget"] for x in s] == [5, 5, 8, 8, 11, 11, 12, 12, 12, 12, 12]
    assert s[0]["epsilon"] == pytest.approx(0.2) and s[10]["epsilon"] == pytest.approx(0.0)
    assert [x["gen_coeff"] for x in s[:5]] == pytest.approx([0.125, 0.25, 0.375, 0.5, 0.5])
    assert [run_tag("iml", True), run_tag("reinforce", "false"), run_tag("supervised", True)] \
        == ["iml-gen", "rl", "supervised"]


def test_the_release_recipe_composes_and_exports_into_runs():
    from hydra import compose, initialize_config_dir
    from omegaconf import OmegaConf

    from ltl_torchrl.train.common import CONFIG_DIR, validate
    from ltl_torchrl.train.parser.config import Config

    with initialize_config_dir(str(CONFIG_DIR), version_base=None):
        raw = OmegaConf.to_container(compose("parser_weak_rational"), resolve=True)
    raw.pop("stage")
    c = validate(raw, Config, "parser")
    w = c.weak
    assert (c.method, w.reward, w.mine, w.select) == ("iml", "rational", 16, "reward")
    assert (w.lexicon, w.weighting, w.memory_keep) == (1.0, "best", 8)
    assert c.run.export == "runs/parser-weak/parser.pt" and c.run.max_minutes <= 14
    assert c.optim.epochs == 6


@pytest.mark.parametrize("overrides, name", [
    ([], "parser-iml-gen"),
    (["method=reinforce"], "parser-rl-gen"),
    (["method=iml", "model.generator=false", "loss.gen_coeff=0"], "parser-iml"),
])
def test_parser_weak_yaml_composes_to_valid_configs(overrides, name):
    from hydra import compose, initialize_config_dir
    from omegaconf import OmegaConf

    from ltl_torchrl.train.common import CONFIG_DIR, validate
    from ltl_torchrl.train.parser.config import Config

    with initialize_config_dir(str(CONFIG_DIR), version_base=None):
        raw = OmegaConf.to_container(compose("parser_weak", overrides), resolve=True)
        pipe = OmegaConf.to_container(compose("pipeline"), resolve=True)
    raw.pop("stage")
    c = validate(raw, Config, "parser")
    assert c.run.name == name and c.run.export == f"checkpoints/{name}.pt"
    assert c.weak.planner == "checkpoints/planner-wide.pt" and c.model.dec_hidden == 128
    p = pipe["parser"]
    assert p["method"] == "iml" and p["skip_if_checkpoint"] is False
    assert not p["run"]["export"].startswith("checkpoints/")  # make run keeps committed models


def test_make_run_trains_the_recipe_of_the_released_weak_parser():
    """`make run` (configs/pipeline.yaml) and configs/parser_weak_rational.yaml differ only in
    where they write and in the planner, which the rational reward does not read."""
    import dataclasses

    from hydra import compose, initialize_config_dir
    from omegaconf import OmegaConf

    from ltl_torchrl.cli import pipeline
    from ltl_torchrl.train.common import CONFIG_DIR, validate
    from ltl_torchrl.train.parser.config import Config

    with initialize_config_dir(str(CONFIG_DIR), version_base=None):
        pipe = OmegaConf.to_container(compose("pipeline"), resolve=True)
        release = OmegaConf.to_container(compose("parser_weak_rational"), resolve=True)
    pipe.pop("stage"), release.pop("stage")
    parser = pipeline.stage_configs(validate(pipe, pipeline.Config, "pipeline"))[1]
    a = dataclasses.asdict(validate(parser, Config, "parser"))
    b = dataclasses.asdict(validate(release, Config, "parser"))
    for c in (a, b):
        c["weak"].pop("planner"), c["run"].pop("name"), c["run"].pop("export")
    assert a == b and a["weak"]["reward"] == "rational"
