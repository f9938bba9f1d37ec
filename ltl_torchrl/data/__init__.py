"""Commands and demonstrations: the synchronous grammars, the demonstration oracle, the
machine-generated dataset (generation, splits, statistics), its files, and demo replay.

>>> from ltl_torchrl.data import generate, replay
>>> ds = generate(num_commands=4, demos=1, seed=0)
>>> demo = ds.splits["train"][0].demos[0]
>>> [list(step) for step in demo.trace] == replay(demo)
True

Command line: ``python -m ltl_torchrl.data {generate,stats,check} ...`` (``--help``).
"""

from .check import check_file, replay
from .dataset import (
    PAPER_STATS,
    VARIANTS,
    Dataset,
    dataset_stats,
    generate,
    stats_table,
)
from .grammar import (
    MACHINE_GRAMMAR,
    OPEN_GRAMMAR,
    Grammar,
    Production,
    Sample,
    load_grammar,
    tokenize,
)
from .io import (
    SPLITS,
    Command,
    DatasetError,
    Demo,
    load_commands,
    load_dataset,
    parse_command,
    write_commands,
)
from .oracle import Solution, solve, solve_batch
from .product import TransitionCache
from .replay import replay_actions, replay_many
from .splits import assign_splits

__all__ = [
    "MACHINE_GRAMMAR", "OPEN_GRAMMAR", "PAPER_STATS", "SPLITS", "VARIANTS", "Command", "Dataset",
    "DatasetError", "Demo", "Grammar", "Production", "Sample", "Solution", "TransitionCache",
    "assign_splits",
    "check_file", "dataset_stats", "generate", "load_commands", "load_dataset", "load_grammar",
    "parse_command", "replay", "replay_actions", "replay_many", "solve", "solve_batch",
    "stats_table", "tokenize", "write_commands",
]  # fmt: skip
