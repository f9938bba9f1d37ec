"""The parser stage end to end on a tiny generated dataset: supervised training reaches a set
accuracy, resumes, and its checkpoint serves the eval and parse command lines (garbage in,
a formula or a message out, never a traceback). Also the seq2seq baseline's plumbing."""

import io
import json

import pytest
from omegaconf import OmegaConf

from ltl_torchrl.data import generate, load_commands, write_commands
from ltl_torchrl.eval import parser as eval_parser
from ltl_torchrl.ltl import parse
from ltl_torchrl.models import load_parser
from ltl_torchrl.parse import main as parse_main
from ltl_torchrl.train.common import CONFIG_DIR, ConfigError, validate
from ltl_torchrl.train.parser.config import Config
from ltl_torchrl.trainer.__main__ import run_stage

TINY = dict(emb_dim=16, enc_hidden=32, dec_hidden=64, dec_emb=16, attn_dim=32, glove=False,
            dropout=0.0)
N = 16  # commands


@pytest.fixture(scope="module")
def data_dir(tmp_path_factory):
    """N commands, one demo each; train = val = test (a memorisation check)."""
    d = tmp_path_factory.mktemp("tiny")
    ds = generate(num_commands=N, demos=1, seed=0)
    commands = [c for split in ds.splits.values() for c in split]
    for split in ("train", "val", "test"):
        write_commands(d / f"{split}.jsonl", commands)
    return d


def cfg(data_dir, out, **over):
    base = {
        "method": "supervised", "data": {"dir": str(data_dir)}, "model": TINY,
        "optim": {"epochs": 30, "batch_size": 4, "lr": 1e-2},
        "loss": {"gen_coeff": 0.1},
        "run": {"root": str(out), "name": "sup", "export": str(out / "parser.pt")},
        "logger": {"wandb": False},
    }
    for k, v in over.items():
        base[k] = {**base.get(k, {}), **v} if isinstance(v, dict) else v
    return base


@pytest.fixture(scope="module")
def trained(data_dir, tmp_path_factory):
    out = tmp_path_factory.mktemp("runs")
    result = run_stage("parser", cfg(data_dir, out))
    return out, result


def test_tiny_supervised_run_reaches_the_set_accuracy(trained):
    out, result = trained
    exact, exec_ = result["best"]
    assert exact >= 0.9 and exec_ >= 0.9, result["history"][-1]
    assert (out / "parser.pt").is_file() and (out / "sup" / "checkpoint.pt").is_file()
    assert (out / "sup" / "csv").is_dir()
    losses = [h["train/loss_parser"] for h in result["history"]]
    assert losses[-1] < 0.2 * losses[0]
    assert "train/loss_gen" in result["history"][0]


def test_rerun_resumes_from_the_last_epoch(trained, data_dir, capsys):
    out, first = trained
    again = run_stage("parser", cfg(data_dir, out, optim={"epochs": 31}))
    assert "resumed" in capsys.readouterr().out
    assert [h["epoch"] for h in again["history"]] == list(range(1, 32))
    with pytest.raises(ConfigError, match="another model"):
        run_stage("parser", cfg(data_dir, out, model={"dec_hidden": 48}))


def test_lr_decay_sets_each_epochs_rate_also_after_a_resume(data_dir, tmp_path):
    over = dict(optim={"epochs": 2, "lr_decay": 0.5})
    first = run_stage("parser", cfg(data_dir, tmp_path, **over))
    again = run_stage("parser", cfg(data_dir, tmp_path, optim={"epochs": 3, "lr_decay": 0.5}))
    rates = [h["train/lr"] for h in again["history"]]
    assert rates == pytest.approx([1e-2, 5e-3, 2.5e-3])
    assert [h["train/lr"] for h in first["history"]] == rates[:2]
    with pytest.raises(ConfigError, match="optim.lr_decay"):
        run_stage("parser", cfg(data_dir, tmp_path, optim={"lr_decay": 0.0}))
    for export in ("", str(tmp_path)):  # no file to write the best parser to
        with pytest.raises(ConfigError, match="run.export=.* must name a file"):
            run_stage("parser", cfg(data_dir, tmp_path, run={"export": export}))


def test_eval_cli_scores_the_checkpoint(trained, data_dir, capsys):
    out, _ = trained
    capsys.readouterr()
    split = str(data_dir / "test.jsonl")
    assert eval_parser.main(["--checkpoint", str(out / "parser.pt"), "--split", split,
                             "--json"]) == 0
    report = json.loads(capsys.readouterr().out)
    assert report["overall"]["n"] == N and report["overall"]["exact"] >= 0.75  # beam, not greedy
    assert set(report["by_class"]) <= {"guarantee", "safety", "obligation", "recurrence",
                                       "persistence", "reactivity"}
    ckpt = str(out / "parser.pt")  # several checkpoints (seeds): each, then mean ± sd
    assert eval_parser.main(["--checkpoint", ckpt, ckpt, "--split", split, "--json"]) == 0
    both = json.loads(capsys.readouterr().out)
    assert [r["checkpoint"] for r in both["runs"]] == [ckpt, ckpt]
    assert both["spread"]["runs"] == 2 and both["spread"]["exact"]["sd"] == 0.0
    assert both["spread"]["exact"]["mean"] == pytest.approx(report["overall"]["exact"])
    assert eval_parser.main(["--checkpoint", ckpt, ckpt, "--split", split]) == 0
    assert "| mean ± sd of 2 runs |" in capsys.readouterr().out
    assert eval_parser.main(["--checkpoint", ckpt, str(out / "none.pt"), "--split", split]) == 2
    assert "none.pt" in capsys.readouterr().err
    args = ["--checkpoint", ckpt, "--split", split, "--json", "--length-penalty", "1",
            "--coverage", "0.5"]  # the beam rescored: the parser's own rescored parses
    assert eval_parser.main(args) == 0
    sentences = [c.sentence for c in load_commands(split)]
    rescored = load_parser(ckpt).parse(sentences, length_penalty=1.0, coverage=0.5)
    predictions = json.loads(capsys.readouterr().out)["predictions"]
    assert predictions == [str(f) for f in rescored] != report["predictions"]
    assert eval_parser.main(["--random", "--split", split]) == 0
    assert f"random (n={N})" in capsys.readouterr().out
    assert eval_parser.main(["--truth", "--split", split, "--json"]) == 0
    assert json.loads(capsys.readouterr().out)["overall"]["exact"] == 1.0
    assert eval_parser.main(["--split", split]) == 2  # no model named
    assert "error:" in capsys.readouterr().err


def test_parse_cli_handles_garbage(trained, capsys, monkeypatch):
    out, _ = trained
    ckpt = str(out / "parser.pt")
    assert parse_main(["--checkpoint", ckpt, "eventually", "take", "the", "apple"]) == 0
    formula, pretty, header, *nbest = capsys.readouterr().out.strip().split("\n")
    assert parse(pretty) is parse(formula)  # the pretty form names the same formula
    assert any(sym in pretty for sym in "□◇")
    assert header.startswith("n-best") and nbest[0].split(None, 1)[1] == formula
    lines = ["", "!!!", "blorf zarg", "the " * 500, "eventually take the apple"]
    monkeypatch.setattr("sys.stdin", io.StringIO("\n".join(lines) + "\n"))
    assert parse_main(["--checkpoint", ckpt]) == 0
    rows = [json.loads(x) for x in capsys.readouterr().out.strip().split("\n")]
    assert [r["sentence"] for r in rows] == lines
    parser = load_parser(ckpt)
    for r in rows:
        assert parse(r["formula"]).size <= parser.config.max_len
    assert "no words" in rows[0]["note"] and "no words" in rows[1]["note"]
    assert rows[2]["unknown_words"] == ["blorf", "zarg"] and "none of the words" in rows[2]["note"]
    assert "first 100 of 500" in rows[3]["note"]
    assert parse_main(["--checkpoint", str(out / "missing.pt"), "x"]) == 2
    assert "does not exist" in capsys.readouterr().err


def test_seq2seq_baseline_trains_and_is_scored_by_plan(data_dir, tmp_path, capsys):
    c = cfg(data_dir, tmp_path, method="seq2seq", optim={"epochs": 2},
            seq2seq={"emb_dim": 16, "hidden": 32, "obs_dim": 16, "glove": False},
            run={"name": "s2s", "export": str(tmp_path / "s2s.pt")})
    result = run_stage("parser", c)
    assert 0.0 <= result["best"][0] <= 1.0
    capsys.readouterr()
    assert eval_parser.main(["--checkpoint", str(tmp_path / "s2s.pt"), "--split",
                             str(data_dir / "test.jsonl"), "--json"]) == 0
    report = json.loads(capsys.readouterr().out)
    assert report["model"] == "seq2seq" and report["overall"]["n_envs"] == N


def test_parser_yaml_matches_the_schema_and_unknown_methods_fail(data_dir, tmp_path):
    raw = OmegaConf.load(CONFIG_DIR / "parser.yaml")
    raw = OmegaConf.to_container(raw, resolve=True)
    assert raw.pop("stage") == "parser"
    raw.pop("defaults")
    conf = validate(raw, Config, "parser")
    assert conf.method == "supervised" and conf.run.export.endswith("parser-supervised.pt")
    with pytest.raises(ConfigError, match="not available"):
        run_stage("parser", cfg(data_dir, tmp_path, method="maml"))


@pytest.mark.parametrize("run, message", [
    ({"export": "checkpoints/parser-supervised.pt"}, "released file"),
    ({"max_minutes": 0}, "run.max_minutes must be > 0"),
    ({"max_minutes": -5}, "run.max_minutes must be > 0"),
])
def test_training_never_replaces_a_released_file_by_default(data_dir, tmp_path, run, message):
    import hashlib

    from ltl_torchrl.train.common import REPO_ROOT

    released = REPO_ROOT / "checkpoints" / "parser-supervised.pt"
    before = hashlib.sha256(released.read_bytes()).hexdigest()
    with pytest.raises(ConfigError, match=message):
        run_stage("parser", cfg(data_dir, tmp_path, run=run))
    assert hashlib.sha256(released.read_bytes()).hexdigest() == before
    assert not (tmp_path / "sup").exists()  # refused before the run directory is made


@pytest.mark.parametrize("over, message", [
    ({"optim": {"epochs": -1}}, "optim.epochs must be >= 1"),
    ({"optim": {"batch_size": 0}}, "optim.batch_size must be >= 1"),
    ({"threads": 0}, "threads must be >= 1"),
])
def test_settings_that_train_nothing_are_refused(data_dir, tmp_path, over, message):
    with pytest.raises(ConfigError, match=message):
        run_stage("parser", cfg(data_dir, tmp_path, **over))


def test_an_empty_validation_split_is_refused(data_dir, tmp_path):
    d = tmp_path / "data"
    d.mkdir()
    (d / "train.jsonl").write_text((data_dir / "train.jsonl").read_text())
    (d / "val.jsonl").write_text("")
    with pytest.raises(ConfigError, match="val.jsonl has no commands"):
        run_stage("parser", cfg(d, tmp_path))


@pytest.mark.parametrize("name, expect", [
    ("parser_everyday", dict(method="supervised", embeddings="minilm", emb_dim=384)),
    ("parser_weak_everyday", dict(method="iml", embeddings="finetune", emb_dim=50)),
    ("parser_everyday_negation", dict(method="supervised", embeddings="minilm", emb_dim=384)),
])
def test_the_everyday_recipes_compose_and_export_into_runs(name, expect):
    from hydra import compose, initialize_config_dir
    from omegaconf import OmegaConf

    from ltl_torchrl.train.common import CONFIG_DIR, validate
    from ltl_torchrl.train.parser.config import Config

    with initialize_config_dir(str(CONFIG_DIR), version_base=None):
        raw = OmegaConf.to_container(compose(name), resolve=True)
    raw.pop("stage")
    c = validate(raw, Config, "parser")
    got = dict(method=c.method, embeddings=c.model.embeddings, emb_dim=c.model.emb_dim)
    assert got == expect
    negation = name.endswith("negation")  # the same recipe on the data with avoidance
    assert (c.data.dir, c.model.max_len) == (f"data/everyday{'-negation' * negation}", 24)
    assert c.model.negation == negation
    assert c.data.paraphrases == (4300 if c.method == "supervised" else 0)
    assert c.run.export.startswith("runs/") and c.weak.mine_constructions == (c.method == "iml")


def test_grammar_paraphrases_raise_exact_on_unseen_formulas(tmp_path):
    """On a real split (validation formulas never in training), 56 training commands plus 600
    grammar pairs (``data.paraphrases``) parse unseen formulas far better than the 56 alone,
    for the same number of updates."""
    d = tmp_path / "data"
    generate(num_commands=80, demos=1, seed=0).save(d)
    base = cfg(d, tmp_path, optim={"epochs": 2, "batch_size": 16, "lr": 1e-2})
    alone = run_stage("parser", {**base, "optim": {**base["optim"], "epochs": 24},
                                 "run": {**base["run"], "name": "alone"}})
    more = run_stage("parser", {**base, "data": {**base["data"], "paraphrases": 600},
                                "run": {**base["run"], "name": "more"}})
    assert more["best"][0] >= alone["best"][0] + 0.15, (alone["best"], more["best"])  # .25 -> .5
    with pytest.raises(ConfigError, match="only for method=supervised"):
        run_stage("parser", {**base, "method": "iml", "data": {**base["data"], "paraphrases": 5}})
    (d / "stats.json").write_text("{}")
    with pytest.raises(ConfigError, match="names no grammar"):
        run_stage("parser", {**base, "data": {**base["data"], "paraphrases": 5}})
