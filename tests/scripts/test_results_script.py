"""``scripts/results.py`` on a tiny generated dataset: the markdown holds every row ("not
trained" for missing checkpoints), its numbers equal an independent ``evaluate`` call, the
learning curve of a weak run directory is plotted, and a missing split is one clear error."""


import pytest
from _scripts import load_script
from PIL import Image

from ltl_torchrl.cli.stages import run_stage
from ltl_torchrl.data import generate, load_commands, write_commands
from ltl_torchrl.eval.parser import evaluate
from ltl_torchrl.models import CompositionalPlanner, load_parser, load_planner
from ltl_torchrl.models.planner_arch import PlannerConfig
from ltl_torchrl.models.planner_checkpoint import save_planner

TINY = dict(emb_dim=16, enc_hidden=32, dec_hidden=64, dec_emb=16, attn_dim=32, glove=False,
            dropout=0.0)
N = 12  # commands



@pytest.fixture(scope="module")
def setup(tmp_path_factory):
    """data/machine/{train,val,test}.jsonl, a tiny supervised parser in ckpt/, an untrained
    planner, and a fake weak run directory with CSV scalars."""
    tmp = tmp_path_factory.mktemp("results")
    data = tmp / "data" / "machine"
    data.mkdir(parents=True)
    ds = generate(num_commands=N, demos=1, seed=0)
    commands = [c for split in ds.splits.values() for c in split]
    for split in ("train", "val", "test"):
        write_commands(data / f"{split}.jsonl", commands)
    ckpt = tmp / "ckpt"
    run_stage("parser", {
        "method": "supervised", "data": {"dir": str(data)}, "model": TINY,
        "optim": {"epochs": 6, "batch_size": 4, "lr": 1e-2},
        "run": {"root": str(tmp / "train"), "name": "sup",
                "export": str(ckpt / "parser-supervised.pt")},
        "logger": {"wandb": False},
    })
    planner = tmp / "planner.pt"
    save_planner(CompositionalPlanner(PlannerConfig()), planner)
    scalars = tmp / "runs" / "parser-rl-gen" / "csv" / "parser-rl-gen" / "scalars"
    for key, values in {"val/exec": [0.2, 0.5, 0.7], "train/reward": [0.1, 0.3, 0.4]}.items():
        (scalars / key).parent.mkdir(parents=True, exist_ok=True)
        (scalars / f"{key}.csv").write_text(
            "".join(f"{i},{v}\n" for i, v in enumerate(values, 1)))
    return tmp, ckpt, planner


def test_results_markdown_rows_and_numbers(setup, capsys):
    tmp, ckpt, planner = setup
    out = tmp / "docs" / "results.md"
    script = load_script("results")
    assert script.main(["--out", str(out), "--planner", str(planner), "--splits", "machine",
                        "--checkpoints", str(ckpt), "--data", str(tmp / "data"),
                        "--runs", str(tmp / "runs")]) == 0
    printed = capsys.readouterr()
    md = out.read_text()
    rows = {line.split("|")[1].strip(): [c.strip() for c in line.split("|")[2:-1]]
            for line in md.split("### Per class")[0].splitlines()  # the main table
            if line.startswith("| ") and "|---" not in line}
    for name in ("Random", "Supervised", "RL", "RL+gen", "IML", "IML+gen",
                 "IML, episode-end reward", "End-to-end baseline",
                 "Named objects (OR of the atoms)", "True formulas"):
        assert name in rows, name
    for name in ("RL", "RL+gen", "IML", "IML+gen", "IML, episode-end reward",
                 "End-to-end baseline"):
        assert rows[name][1] == "not trained"
        assert f"parser-{script.ROWS[[r for r, _ in script.ROWS].index(name)][1]}.pt" in md
    assert "warning: RL on machine" in printed.err and "not trained" in md
    assert "Supervised | 12 |" in printed.out  # the tables go to stdout too
    assert rows["Supervised"][5:] == ["*94.7*", "*36.7*", "*94.9*", "*91.3*"]

    commands = load_commands(tmp / "data" / "machine" / "test.jsonl", require_formula=True)
    net = load_planner(planner)
    expected = {
        "Supervised": evaluate(commands, parser=load_parser(ckpt / "parser-supervised.pt"),
                               planner=net, decode="beam", beam=10),
        "Random": evaluate(commands, planner=net, max_len=20, seed=0),
        "True formulas": evaluate(commands, planner=net, gold="truth"),
        "Named objects (OR of the atoms)": evaluate(commands, planner=net, gold="objects"),
    }
    for name, rep in expected.items():
        agg = rep["overall"]
        assert rows[name][:5] == [str(N)] + [f"{100 * agg[m]:.1f}"
                                             for m in ("exec", "plan", "seq", "exact")], name
    assert rows["True formulas"][1] == "100.0" and rows["True formulas"][4] == "100.0"
    assert rows["Named objects (OR of the atoms)"][4] == "0.0"  # no generated formula is an OR
    sup = expected["Supervised"]["by_class"]
    cls = next(iter(sup))
    assert f"{100 * sup[cls]['exec']:.1f} / {100 * sup[cls]['exact']:.1f}" in md
    assert f"Supervised · {cls} (n=" in md  # the full per-class format_table
    assert str(planner) in md and "scripts/results.py" in md

    png = out.parent / "results_curve_parser-rl-gen.png"
    assert "](results_curve_parser-rl-gen.png)" in md
    with Image.open(png) as im:
        im.verify()


def test_missing_split_is_one_error(setup, capsys, tmp_path):
    tmp, ckpt, planner = setup
    script = load_script("results")
    assert script.main(["--out", str(tmp_path / "r.md"), "--planner", str(planner),
                        "--splits", "machine,open", "--quick", "3", "--checkpoints", str(ckpt),
                        "--data", str(tmp / "data")]) == 2
    err = capsys.readouterr().err
    assert err.startswith("error: split 'open'") and "test.jsonl does not exist" in err
    assert not (tmp_path / "r.md").exists()
