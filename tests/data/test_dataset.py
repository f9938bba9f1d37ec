"""Dataset generation: demos replay and satisfy their formulas, byte-identical files per seed,
the split by formula (and phrasing), statistics and the CLI."""

import json
import random
from collections import Counter

import pytest

from ltl_torchrl.data import (
    OPEN_GRAMMAR,
    SPLITS,
    assign_splits,
    dataset_stats,
    generate,
    load_dataset,
    replay_many,
    stats_table,
)
from ltl_torchrl.data.__main__ import main
from ltl_torchrl.ltl import BASE_ATOMS, accepts, ground, parse


@pytest.fixture(scope="module")
def machine():
    return generate(num_commands=30, demos=3, seed=4)


@pytest.fixture(scope="module")
def open_set():
    return generate(num_commands=20, demos=2, variant="open", seed=1)


def all_commands(ds):
    return [c for s in SPLITS for c in ds.splits[s]]


@pytest.mark.parametrize("name", ["machine", "open_set"])
def test_every_demo_replays_and_satisfies_its_grounded_formula(name, request):
    ds = request.getfixturevalue(name)
    commands = all_commands(ds)
    demos = [(c, d) for c in commands for d in c.demos]
    traces = replay_many([d.map for _, d in demos], [d.actions for _, d in demos])
    for (c, d), trace in zip(demos, traces, strict=True):
        assert [list(s) for s in d.trace] == trace  # stored trace == re-simulation
        f = ground(parse(c.formula))
        sets = [set(s) for s in d.trace]
        assert accepts(f, sets)
        assert not accepts(f, sets[:1])  # never already satisfied at step 0
        # a shortest demonstration ends where an episode under its formula ends: no shorter
        # prefix is accepted (what weak.acceptance=first relies on)
        assert not any(accepts(f, sets[:j]) for j in range(1, len(sets)))
        assert 1 <= len(d.actions) <= 20
        assert set(c.parsed.atoms()) <= set(d.map.objects)  # the command's objects are placed
    assert all(len(c.demos) == (3 if name == "machine" else 2) for c in commands)
    assert len({c.sentence for c in commands}) == len(commands)
    assert len({c.id for c in commands}) == len(commands)


def test_same_seed_gives_byte_identical_files(tmp_path, capsys):
    args = ["generate", "--num-commands", "12", "--demos", "2", "--seed", "5", "--quiet"]
    assert main(args + ["--out", str(tmp_path / "a")]) == 0
    assert main(args + ["--out", str(tmp_path / "b")]) == 0
    assert main(args[:-2] + ["6", "--quiet", "--out", str(tmp_path / "c")]) == 0
    for name in ("train.jsonl", "val.jsonl", "test.jsonl", "stats.json"):
        assert (tmp_path / "a" / name).read_bytes() == (tmp_path / "b" / name).read_bytes()
    assert (tmp_path / "a" / "train.jsonl").read_bytes() != (
        tmp_path / "c" / "train.jsonl"
    ).read_bytes()
    loaded = load_dataset(tmp_path / "a")
    assert {s: len(cs) for s, cs in loaded.items()} == {"train": 8, "val": 2, "test": 2}
    capsys.readouterr()
    assert main(["stats", str(tmp_path / "a")]) == 0
    out = capsys.readouterr().out
    assert (
        "| guarantee |" in out
        and "17.7 ± 8.4" in out
        and "test formulas also in train/val: 0" in out
    )
    assert main(["check", *(str(tmp_path / "a" / f"{s}.jsonl") for s in SPLITS)]) == 0


def test_split_sizes_and_no_shared_formula(machine):
    sizes = {s: len(machine.splits[s]) for s in SPLITS}
    assert sizes == {"train": 20, "val": 5, "test": 5}
    formulas = {s: {c.formula for c in machine.splits[s]} for s in SPLITS}
    assert not formulas["test"] & (formulas["train"] | formulas["val"])
    assert not formulas["val"] & formulas["train"]
    assert machine.stats["split_overlap"]["test_formulas_in_train_or_val"] == 0


def test_assign_splits_groups_by_formula():
    rng = random.Random(0)
    formulas = [f"F f{rng.randrange(120)}" for _ in range(1000)]
    split, report = assign_splits(formulas, random.Random(1))
    assert Counter(split) == {"train": 700, "val": 150, "test": 150}
    by = {s: {f for f, a in zip(formulas, split, strict=True) if a == s} for s in SPLITS}
    assert not by["test"] & (by["train"] | by["val"]) and not by["val"] & by["train"]
    assert report["test_formulas_in_train_or_val"] == 0 and report["test_formulas"] == len(
        by["test"]
    )


def test_assign_splits_reports_forced_overlap():
    formulas = ["F apple"] * 17 + ["F tree"] * 3  # test or val (3 each) cannot avoid F apple
    split, report = assign_splits(formulas, random.Random(0))
    assert Counter(split) == {"train": 14, "val": 3, "test": 3}
    overlap = report["test_formulas_in_train_or_val"] + report["val_formulas_in_train"]
    assert overlap == 1  # the overlap is reported, not hidden


@pytest.fixture(scope="module")
def open_samples():
    rng, seen, samples = random.Random(2), set(), []
    while len(samples) < 600:  # open-grammar commands, distinct sentences as generate() keeps
        s = OPEN_GRAMMAR.sample(rng)
        if s.sentence not in seen:
            seen.add(s.sentence)
            samples.append(s)
    return samples


def seen_phrasings(phrasings, split):
    """Test commands whose phrasing also occurs in train."""
    train = {p for p, a in zip(phrasings, split, strict=True) if a == "train"}
    return sum(1 for p, a in zip(phrasings, split, strict=True) if a == "test" and p in train)


def test_assign_splits_keeps_phrasings_disjoint_when_possible(open_samples):
    formulas, phrasings = [s.formula for s in open_samples], [s.phrasing for s in open_samples]
    split, report = assign_splits(formulas, random.Random(3), phrasings)
    assert Counter(split) == {"train": 420, "val": 90, "test": 90}
    assert report["test_formulas_in_train_or_val"] == 0  # formulas: a hard constraint
    by_formula_only, _ = assign_splits(formulas, random.Random(3))
    assert seen_phrasings(phrasings, by_formula_only) > 30  # formula-only: many shared
    assert seen_phrasings(phrasings, split) <= 5  # grouped by phrasing: (almost) none shared


def test_assign_splits_strata_keep_the_mix_that_phrasings_alone_skew(open_samples):
    formulas, phrasings = [s.formula for s in open_samples], [s.phrasing for s in open_samples]
    strata = [f"{s.cls}/{len(parse(s.formula).atoms())}" for s in open_samples]

    def mix(split, name):  # mean object count and the share of each class in one split
        rows = [(s.cls, len(parse(s.formula).atoms()))
                for s, a in zip(open_samples, split, strict=True) if a == name]
        classes = Counter(c for c, _ in rows)
        return sum(k for _, k in rows) / len(rows), {c: n / len(rows) for c, n in classes.items()}

    skewed, _ = assign_splits(formulas, random.Random(3), phrasings)
    assert mix(skewed, "test")[0] > mix(skewed, "train")[0] + 0.5  # test: the long phrasings
    split, report = assign_splits(formulas, random.Random(3), phrasings, strata=strata)
    assert abs(Counter(split)["test"] - 90) <= 6 and abs(Counter(split)["val"] - 90) <= 6
    train_objects, train_classes = mix(split, "train")
    for name in ("val", "test"):
        objects, classes = mix(split, name)
        assert abs(objects - train_objects) < 0.2
        assert all(abs(share - train_classes.get(c, 0)) < 0.05 for c, share in classes.items())
    for label in set(strata):  # each stratum split 70/15/15 on its own
        n = strata.count(label)
        held = sum(a == "test" for a, t in zip(split, strata, strict=True) if t == label)
        assert held <= int(0.15 * n + 0.5)
    # forced only where one formula outgrows its stratum's room (the commonest one-object ones)
    assert report["test_formulas_in_train_or_val"] <= 0.1 * report["test_formulas"]
    by_formula_only, _ = assign_splits(formulas, random.Random(3), strata=strata)
    held_out = seen_phrasings(phrasings, split) < 0.8 * seen_phrasings(phrasings, by_formula_only)
    assert held_out  # within the strata, phrasings are still held out


def test_open_variant_stats_and_phrasing_report(open_set, machine):
    stats = open_set.stats
    assert stats["variant"] == "open" and stats["num_commands"] == 20
    assert "test_phrasings_in_train" in stats["split_overlap"]
    assert stats["lexicon_size"] > 40  # a broader lexicon than the machine grammar's 37 words
    keys = open_set.phrasings  # each command's phrasing key, the one the split held out
    assert set(keys) == {c.id for c in all_commands(open_set)} and not machine.phrasings
    train = {keys[c.id] for c in open_set.splits["train"]}
    unseen = {keys[c.id] for c in open_set.splits["test"]} - train
    assert len(unseen) == stats["split_overlap"]["test_phrasings"] - stats["split_overlap"][
        "test_phrasings_in_train"]


def test_stats_and_table(machine):
    stats = machine.stats
    assert sum(stats["classes"].values()) == stats["num_commands"] == 30
    assert stats["num_demos"] == 90 and stats["seed"] == 4 and stats["variant"] == "machine"
    rej = stats["rejection"]
    assert rej["maps_drawn"] >= 90 + rej["maps_without_demonstration"] // 2
    assert sum(rej["commands_resampled_by_class"].values()) == rej["commands_resampled"]
    assert stats == json.loads(json.dumps(stats))  # plain JSON data
    again = dataset_stats(machine.splits)
    assert all(stats[k] == v for k, v in again.items())
    table = stats_table(stats)
    assert "| safety |" in table and "| 264 |" in table and "17.7 ± 8.4" in table


def test_generate_rejects_bad_arguments():
    with pytest.raises(ValueError, match="unknown variant"):
        generate(num_commands=2, variant="poetry")
    with pytest.raises(ValueError):
        generate(num_commands=2, demos=3, max_tries=2)


def test_required_objects_mask_matches_base_atoms(machine):
    for c in all_commands(machine):
        for d in c.demos:
            assert set(d.map.objects) <= set(BASE_ATOMS)
