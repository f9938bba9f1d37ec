"""The planner's architecture record (:class:`PlannerConfig`) and interface: its tensordict keys
and flattened observation, what the network (:mod:`.planner`), its TorchRL modules and its files
agree on.
"""

from __future__ import annotations

import dataclasses
from collections.abc import Mapping
from typing import Any

import torch
from torch import Tensor

from ltl_torchrl.envs import world as W
from ltl_torchrl.envs.formula_tensors import NODE_VOCAB

OBS_KEYS = ("window", "inventory", "facing")
OBS_DIM = W.N_CHANNELS * W.VIEW ** 2 + W.N_ITEMS + len(W.MOVES)  # 207: window, inventory, facing
MEMORY_KEY = "memory"
MEMORY_DIM = W.N_CHANNELS * W.MEMORY * W.MEMORY  # 1352: CraftEnv(memory=True)'s memory
HIDDEN_KEY = "planner_hidden"
OUT_KEY = "planner_out"
EMBED_KEY = "planner_embedding"
TREE_FIELDS = ("op", "children", "parent", "height", "num_nodes")


def flatten_observation(window: Tensor, inventory: Tensor, facing: Tensor,
                        memory: Tensor | None = None) -> Tensor:
    """``[*, 8, 5, 5] + [*, 3] + [*, 4] -> [*, 207]`` float (the planner's observation), then
    the ``memory [*, 8, 13, 13]`` if given (``[*, 207 + 1352]``)."""
    parts = [window.flatten(-3).float(), inventory.float(), facing.float()]
    if memory is not None:
        parts.append(memory.flatten(-3).float())
    return torch.cat(parts, dim=-1)


@dataclasses.dataclass(frozen=True)
class PlannerConfig:
    """Architecture of the planner; stored with its weights
    (:func:`~ltl_torchrl.models.planner_checkpoint.save_planner`).

    ``detach_state`` cuts gradients through the recurrent state between steps (the released
    code detaches the GRU hidden state); off by default: full back-propagation through time.
    ``memory_hidden > 0`` adds an input beyond the paper (docs/spec.md §2.6): the memory of the
    cells seen so far (``CraftEnv(memory=True)``), encoded once per row by a shared
    ``Linear(1352, memory_hidden)`` and ReLU and read by every module beside the observation; 0
    (default): the input of docs/spec.md §4.1.
    """

    obs_dim: int = OBS_DIM
    memory_hidden: int = 0
    obs_hidden: int = 64
    rnn_hidden: int = 64
    out_state: int = 32
    num_actions: int = 5
    node_vocab: tuple[str, ...] = NODE_VOCAB
    detach_state: bool = False

    def to_dict(self) -> dict[str, Any]:
        d = dataclasses.asdict(self)
        d["node_vocab"] = list(self.node_vocab)
        return d

    @classmethod
    def from_dict(cls, d: Mapping[str, Any]) -> PlannerConfig:
        unknown = set(d) - {f.name for f in dataclasses.fields(cls)}
        if unknown:
            raise ValueError(f"unknown planner_config fields {sorted(unknown)}")
        d = dict(d)
        if "node_vocab" in d:
            d["node_vocab"] = tuple(d["node_vocab"])
        return cls(**d)

    def architecture(self) -> dict[str, Any]:
        """The fields that decide parameter shapes and meaning (all but ``detach_state``)."""
        d = self.to_dict()
        d.pop("detach_state")
        return d


def check_architecture(stored: PlannerConfig, own: PlannerConfig) -> None:
    """Raise ``ValueError`` naming the fields where ``stored`` and ``own`` differ in
    architecture (every field but ``detach_state``)."""
    a, b = stored.architecture(), own.architecture()
    diff = {k: (a[k], b[k]) for k in a if a[k] != b[k]}
    if diff:
        detail = ", ".join(f"{k}: stored {x!r} vs planner {y!r}" for k, (x, y) in diff.items())
        raise ValueError(f"planner weights are from another architecture ({detail})")
