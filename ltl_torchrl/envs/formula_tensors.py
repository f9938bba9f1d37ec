"""Formula syntax trees as padded tensors, the planner's view of a (grounded) formula.

A formula with ``n`` nodes becomes ``n`` rows in post-order (the order of ``f.rpn()``): children
come before their parent and the root is the last node. A batch of ``N`` formulas is padded to
``M = max_nodes`` nodes and returned as a :class:`~tensordict.TensorDict` with batch ``[N]`` whose
keys live under ``"formula"``:

================================  ===============  ==========================================
key                               shape / dtype    meaning
================================  ===============  ==========================================
``("formula", "op")``             ``[N, M]`` int64  node type, an index in :data:`NODE_VOCAB`;
                                                   ``-1`` for padding
``("formula", "children")``       ``[N, M, 2]``    node index of each child in the same row;
                                                   ``-1`` when absent (atoms, 2nd child of a
                                                   unary operator, padding)
``("formula", "parent")``         ``[N, M]`` int64  node index of the parent; ``-1`` for the root
                                                   and for padding
``("formula", "height")``         ``[N, M]`` int64  ``0`` for leaves, ``1 + max(child heights)``
                                                   otherwise; ``-1`` for padding
``("formula", "num_nodes")``      ``[N]`` int64     ``n``; the root is node ``n - 1``
================================  ===============  ==========================================

This module lives in the env layer so the task env can emit these keys next to the observation:
append :class:`FormulaTrees` to a :class:`~ltl_torchrl.envs.CraftTaskEnv` (it reads the env's
``formula_id``); :func:`formula_spec` is the matching spec. The planner
(``ltl_torchrl.models.planner``) consumes them.

Example:
    >>> from ltl_torchrl.ltl import parse
    >>> td = tree_tensors([parse("F apple"), parse("apple U tree")], max_nodes=4)
    >>> td["formula", "op"].tolist()
    [[0, 13, -1, -1], [0, 5, 16, -1]]
    >>> td["formula", "children"][1, 2].tolist()
    [0, 1]
"""

from __future__ import annotations

import functools
from collections.abc import Callable, Sequence

import numpy as np
import torch
from tensordict import TensorDict
from torchrl.data import Composite, Unbounded
from torchrl.envs.transforms import Transform

from ltl_torchrl.ltl.symbols import PROPOSITIONS

__all__ = [
    "ARITY",
    "FORMULA_KEY",
    "FORMULA_KEYS",
    "FormulaTrees",
    "NODE_VOCAB",
    "OPERATORS",
    "formula_spec",
    "tree_arrays",
    "tree_tensors",
]

#: Operator tokens, each a node type of its own (unary first, then binary).
OPERATORS: tuple[str, ...] = ("G", "F", "X", "!", "U", "&", "|")
#: Node types of the planner, one module each: the 12 propositions, then the operators.
NODE_VOCAB: tuple[str, ...] = tuple(PROPOSITIONS) + OPERATORS
#: Number of children of each node type.
ARITY: dict[str, int] = {
    **{p: 0 for p in PROPOSITIONS},
    **{"G": 1, "F": 1, "X": 1, "!": 1, "U": 2, "&": 2, "|": 2},
}
_TYPE_ID = {tok: i for i, tok in enumerate(NODE_VOCAB)}

FORMULA_KEY = "formula"
FORMULA_KEYS = tuple(
    (FORMULA_KEY, k) for k in ("op", "children", "parent", "height", "num_nodes")
)


@functools.lru_cache(maxsize=65536)
def tree_arrays(formula) -> np.ndarray:
    """The post-order node table of one formula: an ``[n, 5]`` int64 array.

    Columns: ``op, child0, child1, parent, height`` (``-1`` where absent). Cached per formula
    (formulas are hashable and immutable); the returned array is read-only.
    """
    rows: list[list[int]] = []

    def visit(node) -> int:
        kids = [visit(c) for c in node.children]
        if node.op not in _TYPE_ID:
            raise ValueError(
                f"formula {formula} has node {node.op!r}, which is not a planner node type "
                f"(expected one of {NODE_VOCAB}; constants true/false cannot be planned for)"
            )
        if len(kids) != ARITY[node.op]:
            raise ValueError(
                f"formula {formula}: node {node.op!r} has {len(kids)} children, "
                f"expected {ARITY[node.op]}"
            )
        idx = len(rows)
        height = 1 + max(rows[k][4] for k in kids) if kids else 0
        rows.append([_TYPE_ID[node.op], *(kids + [-1, -1])[:2], -1, height])
        for k in kids:
            rows[k][3] = idx
        return idx

    visit(formula)
    arr = np.asarray(rows, dtype=np.int64).reshape(-1, 5)
    arr.setflags(write=False)
    return arr


def tree_tensors(
    formulas: Sequence, max_nodes: int, device: torch.device | str | None = None
) -> TensorDict:
    """Stack the syntax trees of ``formulas`` into a TensorDict of batch ``[N]`` (module doc).

    Raises:
        ValueError: if a formula has more than ``max_nodes`` nodes (the message names it).
    """
    n = len(formulas)
    table = np.full((n, max_nodes, 5), -1, dtype=np.int64)
    num_nodes = np.empty((n,), dtype=np.int64)
    for i, f in enumerate(formulas):
        arr = tree_arrays(f)
        if len(arr) > max_nodes:
            raise ValueError(
                f"formula {f} has {len(arr)} nodes, more than max_nodes={max_nodes} "
                f"(raise max_nodes, or filter formulas by size)"
            )
        table[i, : len(arr)] = arr
        num_nodes[i] = len(arr)
    t = torch.from_numpy(table).to(device)
    return TensorDict(
        {
            FORMULA_KEY: TensorDict(
                {
                    "op": t[..., 0],
                    "children": t[..., 1:3],
                    "parent": t[..., 3],
                    "height": t[..., 4],
                    "num_nodes": torch.from_numpy(num_nodes).to(device),
                },
                batch_size=[n],
            )
        },
        batch_size=[n],
        device=device,
    )


def formula_spec(
    max_nodes: int, batch_size: Sequence[int] = (), device: torch.device | str | None = None
) -> Composite:
    """The observation spec of the ``"formula"`` entries (for the task env's specs)."""
    b = tuple(batch_size)
    m = max_nodes

    def ints(*shape: int) -> Unbounded:
        return Unbounded(shape=(*b, *shape), dtype=torch.int64, device=device)

    return Composite(
        {
            FORMULA_KEY: Composite(
                op=ints(m),
                children=ints(m, 2),
                parent=ints(m),
                height=ints(m),
                num_nodes=ints(),
                shape=b,
                device=device,
            )
        },
        shape=b,
        device=device,
    )


class FormulaTrees(Transform):
    """Adds the ``("formula", ...)`` tree entries of each row's formula, looked up by id.

    For :class:`~ltl_torchrl.envs.CraftTaskEnv`, whose rows carry ``formula_id`` into the env's
    registry ``env.task_formulas`` (the grounded formulas the task checks): on every reset the
    trees of the rows' formulas are written next to the observation, and every step carries them
    over (a row's formula only changes at a reset), so that a policy and the collected data see
    them. Trees are cached per formula (:func:`tree_arrays`); nothing grows with the registry.

    Args:
        max_nodes: ``M``, the node padding (a formula with more nodes raises ``ValueError``).
        formulas: the registry: a sequence indexed by id, or a callable returning it. Default:
            the ``task_formulas`` of the base env.
        in_key: the id entry. Default ``"formula_id"``.

    Example:
        >>> from torchrl.envs import TransformedEnv
        >>> from ltl_torchrl.envs import CraftTaskEnv
        >>> from ltl_torchrl.ltl import parse
        >>> env = TransformedEnv(CraftTaskEnv(formulas=[parse("F apple")], batch_size=[2]),
        ...                      FormulaTrees(max_nodes=8))
        >>> env.reset()["formula", "num_nodes"].tolist()   # F (closer_apple U apple)
        [4, 4]
    """

    def __init__(self, max_nodes: int,
                 formulas: Sequence | Callable[[], Sequence] | None = None,
                 in_key: str = "formula_id"):
        super().__init__(in_keys=[in_key], out_keys=list(FORMULA_KEYS))
        self.max_nodes = max_nodes
        self._formulas = formulas

    def _registry(self) -> Sequence:
        if self._formulas is None:
            parent = self.parent
            env = getattr(parent, "base_env", parent)
            if env is None or not hasattr(env, "task_formulas"):
                raise RuntimeError(
                    "FormulaTrees needs a registry: pass formulas=..., or use it on a "
                    "CraftTaskEnv (which has task_formulas)"
                )
            return env.task_formulas
        return self._formulas() if callable(self._formulas) else self._formulas

    def _call(self, next_tensordict):
        ids = next_tensordict.get(self.in_keys[0])
        registry = self._registry()
        forms = [registry[i] for i in ids.reshape(-1).tolist()]
        trees = tree_tensors(forms, self.max_nodes, device=ids.device)
        next_tensordict.set(FORMULA_KEY, trees[FORMULA_KEY].reshape(ids.shape))
        return next_tensordict

    forward = _call

    def _reset(self, tensordict, tensordict_reset):
        return self._call(tensordict_reset)

    def _step(self, tensordict, next_tensordict):
        key = self.in_keys[0]
        trees = tensordict.get(FORMULA_KEY, None)
        if trees is not None and torch.equal(tensordict.get(key), next_tensordict.get(key)):
            next_tensordict.set(FORMULA_KEY, trees.clone())
            return next_tensordict
        return self._call(next_tensordict)

    def transform_observation_spec(self, observation_spec: Composite) -> Composite:
        observation_spec.update(
            formula_spec(self.max_nodes, observation_spec.shape, observation_spec.device)
        )
        return observation_spec
