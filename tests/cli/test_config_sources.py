"""One source per setting (issue #29): the stages' schema defaults are the shipped recipes, every
YAML file of ``configs/`` holds only what it changes, and every config name and group option
composes to a config its stage accepts (:mod:`ltl_torchrl.cli.stages`)."""

from __future__ import annotations

import dataclasses
import json
import shutil
import subprocess
import sys
from pathlib import Path

import pytest
from hydra import compose as hydra_compose
from hydra import initialize_config_dir
from omegaconf import OmegaConf

from ltl_torchrl.cli import pipeline
from ltl_torchrl.cli.stages import SECTIONS, STAGES, compose, register_configs, schema
from ltl_torchrl.train.common import CONFIG_DIR, REPO_ROOT, validate

CONFIGS = Path(CONFIG_DIR)
NAMES = sorted(p.stem for p in CONFIGS.glob("*.yaml") if p.stem != "hydra_defaults")
YAMLS = sorted(str(p.relative_to(CONFIGS)) for p in CONFIGS.rglob("*.yaml"))
# A group option is composed into a config that selects it: (config name, its choice).
HOSTS = {"method": "parser", "weak": "parser", "logger": "parser"}


def stage_configs(name: str, overrides: list[str] = ()) -> dict[str, object]:
    """``{stage: validated schema object}`` of a config name (the pipeline: its four
    sections)."""
    raw = compose(name, overrides)
    stage = raw.pop("stage")
    cfg = validate(raw, schema(stage), stage)
    if stage != "pipeline":
        return {stage: cfg}
    data, parser, _, ev, rep = pipeline.stage_configs(cfg)
    return {s: validate(c, schema(s), s)
            for s, c in (("data", data), ("parser", parser), ("eval", ev), ("report", rep))}


def as_dict(obj) -> dict:
    return dataclasses.asdict(obj)


@pytest.mark.parametrize("name", NAMES)
def test_every_config_name_composes_to_a_valid_config(name):
    assert stage_configs(name)


def test_the_stages_and_the_pipelines_sections():
    """One command per verb: data generation and evaluation are no Hydra stages (their one
    command is ``python -m ltl_torchrl.data generate`` / ``python -m ltl_torchrl.eval``), only
    sections of the pipeline, and no config name launches them."""
    assert set(STAGES) == {"planner", "parser", "pipeline"}
    assert set(SECTIONS) == {"data", "eval", "report"}
    assert not set(SECTIONS) & set(NAMES)
    assert {compose(name)["stage"] for name in NAMES} == set(STAGES)


@pytest.mark.parametrize("stage", [s for s in STAGES if s != "pipeline"])
def test_a_stage_file_is_its_schemas_defaults(stage):
    """``--config-name <stage>`` is the shipped recipe, and that recipe is the schema's defaults:
    the stage file names no setting."""
    assert as_dict(stage_configs(stage)[stage]) == as_dict(schema(stage)())


def test_the_planner_schema_defaults_are_the_recipe_of_planner_narrow():
    """The planner schema's defaults are the config recorded beside the committed
    checkpoints/planner-narrow.pt (all but what `recipe_differences` ignores)."""
    from ltl_torchrl.train.planner.pretrain import recipe_differences

    cfg = schema("planner")()
    cfg.env.shaping_gamma = cfg.loss.gamma  # resolved at run time, as stored
    stored = json.loads((REPO_ROOT / "checkpoints" / "planner-narrow.json").read_text())
    assert recipe_differences(cfg, stored["config"]) == []
    assert cfg.run.export == "checkpoints/planner-narrow.pt"


def _leaves(node, prefix=()):
    """``(key path, value)`` of every value a YAML body sets (lists and ``{}`` are values)."""
    if isinstance(node, dict) and node:
        for key, value in node.items():
            if prefix or key != "defaults":
                yield from _leaves(value, (*prefix, key))
    else:
        yield prefix, node


def _host(path: str) -> tuple[str, list[str]]:
    """The config name and overrides that compose the YAML file ``path`` (relative)."""
    parts = Path(path).with_suffix("").parts
    if parts == ("hydra_defaults",):  # Hydra's own settings: any stage
        return "parser", []
    if len(parts) == 1:
        return parts[0], []
    if parts[0] == "variant":  # variant/<option> or variant/<stage or section>/<option>
        host = parts[1] if len(parts) == 3 and parts[1] in STAGES else "pipeline"
        return host, [f"variant={parts[-1]}"]
    return HOSTS[parts[0]], [f"{parts[0]}={parts[1]}"]


@pytest.fixture(scope="module")
def config_copy(tmp_path_factory) -> Path:
    copy = tmp_path_factory.mktemp("configs") / "configs"
    shutil.copytree(CONFIGS, copy)
    return copy


def _compose_in(config_dir: Path, name: str, overrides: list[str], hydra: bool = False) -> dict:
    """The resolved config (with ``hydra``: Hydra's own node, unresolved, beside it)."""
    register_configs()
    with initialize_config_dir(str(config_dir), version_base=None):
        cfg = hydra_compose(name, overrides, return_hydra_config=hydra)
        return OmegaConf.to_container(cfg, resolve=not hydra)


@pytest.mark.parametrize("path", YAMLS)
def test_no_yaml_value_restates_what_it_would_be_without_it(path, config_copy):
    """Each value a YAML file sets changes the config that file is composed into: deleting it
    must change the resolved config. For a stage file that means no value equal to the
    schema's default; for a file built on another (a `defaults` entry) no value equal to what
    that one gives. Interpolations (wiring, not values) are exempt."""
    name, overrides = _host(path)
    text = (CONFIGS / path).read_text()
    header = "".join(ln + "\n" for ln in text.splitlines() if ln.startswith("# @package"))
    body = OmegaConf.to_container(OmegaConf.load(CONFIGS / path) or OmegaConf.create())
    hydra = path == "hydra_defaults.yaml"
    full = _compose_in(config_copy, name, overrides, hydra)
    restated = []
    try:
        for keys, value in _leaves(body):
            if not keys or isinstance(value, str) and "${" in value:
                continue
            less = OmegaConf.create(body)
            parent = OmegaConf.select(less, ".".join(keys[:-1])) if len(keys) > 1 else less
            del parent[keys[-1]]
            (config_copy / path).write_text(header + OmegaConf.to_yaml(less))
            if _compose_in(config_copy, name, overrides, hydra) == full:
                restated.append(f"{'.'.join(keys)}: {value!r}")
    finally:
        (config_copy / path).write_text(text)
    assert not restated, f"{path} restates what it would be without it: {restated}"


def test_seed_threads_logger_and_the_reward_planner_are_set_in_no_yaml_file():
    """``seed``, ``threads``, the ``logger`` settings and ``weak.planner`` have their one value in
    the schemas (``configs/logger/`` selects among logger settings; the pipeline ties its
    parser's reward planner to the planner it evaluates with, by interpolation)."""
    for path in YAMLS:
        body = OmegaConf.to_container(OmegaConf.load(CONFIGS / path) or OmegaConf.create())
        for keys, value in _leaves(body):
            assert not {"seed", "threads"} & set(keys), (path, keys)
            assert "logger" not in keys, (path, keys)
            if keys[-2:] == ("weak", "planner"):
                assert (path, value) == ("pipeline.yaml", "${eval.planner}")


@pytest.mark.parametrize("name, overrides, other, other_overrides", [
    # the open release recipe (docs/weak.md "Recipe": $R $NOLEX $NOREC data.dir=data/open)
    ("parser_weak_rational", ["weak=rational", "variant=open"], "parser_weak_rational",
     ["weak.lexicon=0", "weak.weighting=uniform", "weak.memory_keep=0", "weak.recombine=0",
      "weak.recombine_long=true", "optim.epochs=30", "run.max_minutes=11",
      "data.dir=data/open"]),
    # the open weak release (docs/weak.md "Recipe"): that recipe, frozen GloVe, 6 epochs
    ("parser_weak_open", [], "parser_weak_rational",
     ["weak=rational", "variant=open", "model.embeddings=frozen", "optim.epochs=6",
      "run.max_minutes=60", "run.name=parser-weak-open"]),
    ("parser", ["method=iml"], "parser_weak", []),
    ("parser_everyday", ["variant=machine"], "parser_everyday",
     ["data.dir=data/machine", "model.max_len=20"]),
    # the open supervised release (docs/parser.md "Open-lexicon split")
    ("parser_open", [], "parser", ["variant=open", "data.paraphrases=4300", "optim.epochs=5",
                                   "run.max_minutes=60", "run.name=parser-open",
                                   "run.export=runs/parser-open/parser.pt"]),
])
def test_groups_select_what_the_key_overrides_set(name, overrides, other, other_overrides):
    assert (as_dict(stage_configs(name, overrides)["parser"])
            == as_dict(stage_configs(other, other_overrides)["parser"]))


def test_group_choices_on_the_command_line():
    rl = stage_configs("parser_weak", ["method=reinforce", "model.generator=false"])["parser"]
    assert (rl.method, rl.model.dec_hidden, rl.run.name) == ("reinforce", 128, "parser-rl")
    assert rl.run.export == "checkpoints/parser-rl.pt"
    s2s = stage_configs("parser", ["method=seq2seq"])["parser"]
    assert (s2s.method, s2s.model.dec_hidden, s2s.run.name) == ("seq2seq", 256, "parser-seq2seq")
    data = stage_configs("pipeline", ["variant=everyday"])["data"]
    assert (data.variant, data.out) == ("everyday", "data/everyday")
    ev = stage_configs("pipeline", ["variant=open"])["eval"]
    assert ev.split == "data/open/test.jsonl"
    planner = stage_configs("planner", ["variant=everyday", "logger=csv"])["planner"]
    assert planner.env.class_weights["until"] == 3 and planner.eval.constructions == 100
    assert planner.logger.wandb is False and planner.run.export == "checkpoints/planner-narrow.pt"
    everyday = as_dict(stage_configs("planner_everyday")["planner"])
    assert everyday == as_dict(stage_configs("planner_more", [
        "variant=everyday", "model.init=checkpoints/planner.pt", "imitation.demos=60000",
        "dagger.rounds=1", "dagger.init=", "run.name=planner-everyday",
        "run.export=runs/planner-everyday/planner.pt"])["planner"])


def test_the_pipeline_wires_its_stages_by_interpolation():
    """One variant, one name and one planner for the four stages of `make run`."""
    s = stage_configs("pipeline", ["variant=everyday", "name=x", "eval.planner=p.pt"])
    assert (s["data"].variant, s["data"].out) == ("everyday", "data/everyday")
    assert s["parser"].data.dir == "data/everyday" and s["parser"].model.max_len == 24
    assert s["eval"].split == "data/everyday/test.jsonl"
    assert s["parser"].weak.planner == s["eval"].planner == "p.pt"
    assert (s["parser"].run.name, s["parser"].run.export) == ("x-parser", "runs/x/parser-weak.pt")
    assert s["eval"].checkpoint == s["parser"].run.export
    assert as_dict(s["report"].run) == as_dict(s["eval"].run) == {"root": "runs", "name": "x"}
    assert s["report"].parser_run == "runs/x-parser"
    rl = stage_configs("pipeline", ["method@parser=reinforce", "weak@parser=paper"])["parser"]
    assert (rl.method, rl.weak.reward, rl.model.dec_hidden) == ("reinforce", "planner", 128)


def test_the_pipeline_fills_in_no_setting_of_its_own():
    """``stage_configs`` passes the sections on as given: the wiring is the YAML's, the defaults
    the schemas' (``parser.skip_if_checkpoint``'s: the pipeline schema's), none restated in
    Python."""
    cfg = validate({"data": {"seed": 1}, "parser": {"method": "iml"}}, schema("pipeline"),
                   "pipeline")
    assert pipeline.stage_configs(cfg) == ({"seed": 1}, {"method": "iml"}, False, {}, {})
    raw = compose("pipeline")
    raw.pop("stage")
    assert pipeline.stage_configs(validate(raw, schema("pipeline"), "pipeline"))[2] is False


def test_help_lists_the_config_groups():
    proc = subprocess.run([sys.executable, "-m", "ltl_torchrl.trainer", "--help"],
                          capture_output=True, text=True, timeout=300, cwd=REPO_ROOT)
    assert proc.returncode == 0, proc.stderr[-2000:]
    groups = proc.stdout.split("== Configuration groups ==")[1].split("== Config ==")[0]
    for line in ("logger: csv, online, tensorboard, wandb",
                 "method: iml, reinforce, seq2seq, supervised",
                 "variant: everyday, machine, open",
                 "weak: paper, rational, rational_lexicon"):
        assert line in groups.splitlines(), groups
