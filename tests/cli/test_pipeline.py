"""The pipeline stage end to end on a tiny dataset (data → parser → eval → report), its eval
step's Plan with an (untrained) planner checkpoint, its data step's reuse of a dataset, and its
eval step's input errors (:mod:`ltl_torchrl.cli.pipeline`)."""

import json

import pytest
from PIL import Image

from ltl_torchrl.cli import pipeline
from ltl_torchrl.cli.pipeline import DataConfig, EvalConfig, ReportConfig, RunConfig
from ltl_torchrl.cli.stages import run_stage
from ltl_torchrl.models import CompositionalPlanner
from ltl_torchrl.models.planner_arch import PlannerConfig
from ltl_torchrl.models.planner_checkpoint import save_planner
from ltl_torchrl.train.common import ConfigError

TINY = dict(emb_dim=16, enc_hidden=32, dec_hidden=64, dec_emb=16, attn_dim=32, glove=False,
            dropout=0.0)


def pipeline_cfg(tmp, planner, name="tiny"):
    """A dict config: no YAML composes it, so it wires its sections itself."""
    runs, data = str(tmp / "runs"), str(tmp / "data")
    return {
        "data": {"out": data, "num_commands": 20, "demos": 1, "seed": 0},
        "parser": {"method": "supervised", "skip_if_checkpoint": True, "model": TINY,
                   "optim": {"epochs": 2, "batch_size": 8, "lr": 1e-2},
                   "data": {"dir": data},
                   "run": {"root": runs, "name": "parser", "export": str(tmp / "parser.pt")},
                   "logger": {"wandb": False}},
        "eval": {"planner": str(planner), "beam": 2, "checkpoint": str(tmp / "parser.pt"),
                 "split": f"{data}/test.jsonl", "run": {"root": runs, "name": name}},
        "report": {"tracks": 2, "parser_run": f"{runs}/parser",
                   "run": {"root": runs, "name": name}},
    }


@pytest.fixture(scope="module")
def piped(tmp_path_factory):
    tmp = tmp_path_factory.mktemp("pipe")
    return tmp, run_stage("pipeline", pipeline_cfg(tmp, tmp / "no-planner.pt"))


def test_pipeline_writes_the_report_table_and_valid_pngs(piped):
    tmp, out = piped
    run = tmp / "runs" / "tiny"
    report = (run / "report.md").read_text()
    assert out["report"] == str(run / "report.md")
    assert "| parser (beam 2) (n=" in report and "| random (n=" in report
    assert "Plan skipped" in report and "demonstrations" in report
    pngs = sorted(run.glob("*.png"))
    assert (run / "parser_curve.png") in pngs and (run / "track_1.png") in pngs
    for png in pngs:
        assert f"]({png.name})" in report
        with Image.open(png) as im:
            im.verify()
        with Image.open(png) as im:
            assert im.size[0] > 0 and im.size[1] > 0
    result = json.loads((run / "eval.json").read_text())
    for rep in result["reports"].values():
        for agg in [rep["overall"], *rep["by_class"].values()]:
            for m in ("exec", "seq", "exact"):
                assert 0.0 <= agg[m] <= 1.0
            assert "plan" not in agg


def test_eval_and_report_with_a_planner_reuse_the_checkpoint(piped, capsys):
    tmp, _ = piped
    planner = tmp / "planner.pt"
    save_planner(CompositionalPlanner(PlannerConfig()), planner)
    cfg = pipeline_cfg(tmp, planner, "tiny-plan")
    stamp = (tmp / "parser.pt").stat().st_mtime_ns
    out = run_stage("pipeline", cfg)
    assert (tmp / "parser.pt").stat().st_mtime_ns == stamp  # skip_if_checkpoint: no retraining
    assert "reusing" in capsys.readouterr().out
    plan = out["eval"]["reports"]["parser"]["overall"]["plan"]
    assert 0.0 <= plan <= 1.0
    report = (tmp / "runs" / "tiny-plan" / "report.md").read_text()
    assert "planner's greedy episode" in report and "Plan skipped" not in report


def test_the_data_step_generates_then_reuses(tmp_path, capsys):
    """The pipeline's data step writes the splits once; a second run reuses them (overwrite
    regenerates)."""
    out = pipeline.make_data(DataConfig(out=str(tmp_path / "d"), num_commands=12, demos=1))
    first = (out / "train.jsonl").read_bytes()
    capsys.readouterr()
    assert pipeline.make_data(DataConfig(out=str(out), num_commands=12, demos=1, seed=1)) == out
    assert "reusing" in capsys.readouterr().out
    assert (out / "train.jsonl").read_bytes() == first and len(first.splitlines()) >= 7


def test_the_data_step_writes_what_the_data_cli_writes(tmp_path):
    """One generator: the pipeline's data step and ``python -m ltl_torchrl.data generate``
    write the same splits for the same settings."""
    from ltl_torchrl.cli.data import main as data_main

    step = pipeline.make_data(DataConfig(out=str(tmp_path / "step"), num_commands=12, demos=1))
    assert data_main(["generate", "--out", str(tmp_path / "cli"), "--num-commands", "12",
                      "--demos", "1", "--quiet"]) == 0
    for split in ("train", "val", "test"):
        assert (step / f"{split}.jsonl").read_bytes() == \
            (tmp_path / "cli" / f"{split}.jsonl").read_bytes()


def test_the_eval_step_missing_checkpoint_is_a_config_error(tmp_path):
    missing = tmp_path / "nope.pt"
    with pytest.raises(ConfigError, match=str(missing)):
        pipeline.evaluate_parser(EvalConfig(checkpoint=str(missing),
                                            run=RunConfig(root=str(tmp_path))))
    assert not (tmp_path / "eval").exists()


def test_the_eval_step_missing_split_is_a_config_error(piped, tmp_path):
    tmp, _ = piped
    missing = tmp_path / "test.jsonl"
    with pytest.raises(ConfigError, match=f"split {missing}"):
        pipeline.evaluate_parser(EvalConfig(checkpoint=str(tmp / "parser.pt"),
                                            split=str(missing),
                                            run=RunConfig(root=str(tmp_path))))
    assert not (tmp_path / "eval").exists()


def test_the_report_step_needs_the_eval_result(tmp_path):
    with pytest.raises(ConfigError, match="eval.json"):
        pipeline.report(ReportConfig(run=RunConfig(root=str(tmp_path), name="none")))


def test_a_missing_split_stops_the_pipeline_at_its_eval_step(piped, tmp_path):
    """Through the pipeline: the data and parser steps reuse what is there, then the eval
    step's missing split is a ConfigError (one `error:` line from the command line)."""
    tmp, _ = piped
    cfg = pipeline_cfg(tmp, tmp / "no-planner.pt", "tiny-missing")
    missing = tmp_path / "test.jsonl"
    cfg["eval"]["split"] = str(missing)
    with pytest.raises(ConfigError, match=f"split {missing}"):
        run_stage("pipeline", cfg)
    assert not (tmp / "runs" / "tiny-missing").exists()


def test_pipeline_checks_every_group_before_running(tmp_path):
    cfg = pipeline_cfg(tmp_path, tmp_path / "planner.pt")
    cfg["report"]["trakcs"] = 3
    with pytest.raises(ConfigError, match="report"):
        run_stage("pipeline", cfg)
    assert not (tmp_path / "data").exists()  # nothing ran


def _compose(name: str, overrides: list[str] = ()) -> dict:
    """``configs/<name>.yaml`` with ``overrides``, composed by Hydra as the CLI does."""
    from ltl_torchrl.cli.stages import compose

    return compose(name, list(overrides))


def test_make_reproduce_commands_compose_to_valid_stage_configs():
    """Every `python -m ltl_torchrl.trainer` line of the Makefile's `reproduce` recipe gives
    configs the stages accept (the recipe takes an hour, so CI checks its wiring)."""
    import shlex

    from ltl_torchrl.cli.stages import stage_module
    from ltl_torchrl.train.common import REPO_ROOT, validate

    text = (REPO_ROOT / "Makefile").read_text().replace("\\\n", " ")
    recipe = text.split("\nreproduce:")[1].split("\n\n")[0]
    commands = [shlex.split(line.split("-m ltl_torchrl.trainer", 1)[1])
                for line in recipe.splitlines() if "-m ltl_torchrl.trainer" in line]
    assert len(commands) == 4
    seen = []
    for args in commands:
        name = "pipeline"
        if args[:1] == ["--config-name"]:
            name, args = args[1], args[2:]
        raw = _compose(name, args)
        seen.append((raw.pop("stage"), raw))
    assert [stage for stage, _ in seen] == ["planner", "planner", "planner", "pipeline"]
    narrow, wide, more = (validate(raw, stage_module("planner").Config, "planner")
                          for _, raw in seen[:3])
    rows = f"{narrow.run.root}/{narrow.run.name}/dagger.pt"
    assert wide.dagger.init == more.dagger.init == rows
    assert wide.model.rnn_hidden > narrow.model.rnn_hidden
    assert more.model.init == wide.run.export and more.model.rnn_hidden == wide.model.rnn_hidden
    assert more.imitation.demos > wide.imitation.demos
    pipe = validate(seen[3][1], pipeline.Config, "pipeline")
    data, parser, skip, ev, rep = pipeline.stage_configs(pipe)
    assert parser["weak"]["planner"] == ev["planner"] == more.run.export
    assert not skip and parser["method"] == "iml"


@pytest.mark.parametrize("config_name, released", [("planner", "planner-narrow"),
                                                    ("planner_wide", "planner-wide"),
                                                    ("planner_more", "planner"),
                                                    ("planner_everyday_avoid", "planner-everyday")])
def test_planner_yamls_are_the_recipes_of_the_committed_planners(config_name, released):
    """`--config-name planner` (resp. `planner_wide`, `planner_more`, `planner_everyday_avoid`)
    with no overrides composes to the config recorded beside `checkpoints/planner-narrow.pt`
    (resp. `planner-wide.pt`, `planner.pt`, `planner-everyday.pt`), all but the `run`
    group, the logger and the path of the first stage's rows, so the documented commands are
    the ones that made them (and may rewrite them: `check_export`)."""
    import json

    from ltl_torchrl.cli.stages import stage_module
    from ltl_torchrl.train.common import REPO_ROOT, validate
    from ltl_torchrl.train.planner.pretrain import recipe_differences

    raw = _compose(config_name)
    raw.pop("stage")
    cfg = validate(raw, stage_module("planner").Config, "planner")
    cfg.env.shaping_gamma = cfg.loss.gamma  # resolved at run time, as stored
    stored = json.loads((REPO_ROOT / "checkpoints" / f"{released}.json").read_text())["config"]
    assert recipe_differences(cfg, stored) == []
    cfg.dagger.samples += 1
    assert recipe_differences(cfg, stored) == ["dagger.samples"]
    if config_name == "planner_everyday_avoid":  # a variant: exported into runs/, then copied
        assert cfg.run.export == "runs/planner-everyday-avoid/planner.pt"
    else:
        assert cfg.run.export == f"checkpoints/{released}.pt"


def test_the_planner_rl_yaml_fine_tunes_the_release_into_runs():
    """`--config-name planner_rl`: PPO with the behaviour-cloning term from the released
    planner, failure-weighted classes, exporting under runs/ (never over a release)."""
    from ltl_torchrl.cli.stages import stage_module
    from ltl_torchrl.train.common import validate

    raw = _compose("planner_rl")
    raw.pop("stage")
    cfg = validate(raw, stage_module("planner").Config, "planner")
    assert cfg.model.init == "checkpoints/planner.pt" and cfg.loss.kind == "ppo"
    assert cfg.train.bc_coeff > 0 and cfg.imitation.epochs == 0 and cfg.dagger.rounds == 0
    weights = cfg.env.class_weights
    assert max(weights, key=weights.get) == "safety"
    assert cfg.run.export.startswith("runs/")
