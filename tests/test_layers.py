"""The package's layers import only the layers below them, and no module imports itself back.

Bottom to top: ``runtime`` (checkpoint files, run directories; no other ``ltl_torchrl``
module), ``ltl``, ``envs``, ``data``, ``models``, ``losses``, ``eval``, ``collectors``,
``train`` (the training library; its subpackages ``train.planner`` and ``train.parser`` import
neither each other), ``api`` (the five-minute library), ``cli`` (every command line's logic),
then the top: the entry points, i.e. every ``__main__`` module (``python -m ltl_torchrl.<x>``),
the ``ltl_torchrl.parse`` shim, the package's own ``__init__`` and that of the launcher package
``ltl_torchrl.trainer`` (a docstring only: ``python -m ltl_torchrl.trainer`` runs its
``__main__``). Every module of the package is parsed with :mod:`ast`; every import of an
``ltl_torchrl`` module (absolute or relative, at module level or inside a function) is mapped
to its layer, and one of a layer above the importer's is a violation; so is an import cycle.
An entry point is a shim: a few lines that call ``ltl_torchrl.cli.<x>.main``.
"""

from __future__ import annotations

import ast
from pathlib import Path

import pytest

PACKAGE = "ltl_torchrl"
PACKAGE_DIR = Path(__file__).resolve().parents[1] / PACKAGE
LAYERS = ("runtime", "ltl", "envs", "data", "models", "losses", "eval", "collectors", "train",
          "api", "cli", "top")
RANK = {name: i for i, name in enumerate(LAYERS)}
#: The entry points besides the ``__main__`` modules: ``python -m ltl_torchrl.parse``'s shim and
#: the launcher package of ``python -m ltl_torchrl.trainer`` (its ``__init__``).
LAUNCHER = f"{PACKAGE}.trainer"
ENTRY_MODULES = {f"{PACKAGE}.parse", LAUNCHER}
#: Subpackages of one layer that must not import each other.
SIBLINGS = (f"{PACKAGE}.train.planner", f"{PACKAGE}.train.parser")

#: Known violations, ``(importing module, imported module): reason``. Each entry must still be
#: a violation (a stale one fails :func:`test_allow_list_is_current`); anything else fails
#: :func:`test_no_module_imports_a_layer_above_its_own`. Empty: a lower layer that needs a
#: file or checkpoint helper takes it from ltl_torchrl/runtime.py.
ALLOWED: dict[tuple[str, str], str] = {}


def module_name(path: Path) -> str:
    """``ltl_torchrl/eval/report.py`` -> ``ltl_torchrl.eval.report`` (a package: its name)."""
    parts = path.relative_to(PACKAGE_DIR.parent).with_suffix("").parts
    return ".".join(parts[:-1] if parts[-1] == "__init__" else parts)


def is_entry_point(module: str) -> bool:
    """A ``__main__`` module, the ``parse`` shim or the package itself."""
    return module == PACKAGE or module in ENTRY_MODULES or module.endswith(".__main__")


def layer_of(module: str) -> str:
    """The layer of an ``ltl_torchrl`` module name (the entry points are the top)."""
    parts = module.split(".")
    assert parts[0] == PACKAGE, module
    if is_entry_point(module):
        return "top"
    if parts[1] not in RANK:
        raise KeyError(f"{module}: no layer for {parts[1]!r}; add it to tests/test_layers.py")
    return parts[1]


def imported_modules(source: str, module: str, is_package: bool) -> list[tuple[int, str]]:
    """``(line, module name)`` of every ``ltl_torchrl`` import in ``source`` (of ``module``),
    relative ones resolved; ``from ltl_torchrl import x`` names ``ltl_torchrl.x`` when ``x`` is
    a subpackage or module, else the package itself."""
    package = module.split(".") if is_package else module.split(".")[:-1]
    found: list[tuple[int, str]] = []
    for node in ast.walk(ast.parse(source)):
        if isinstance(node, ast.Import):
            found += [(node.lineno, a.name) for a in node.names]
        elif isinstance(node, ast.ImportFrom):
            if node.level:
                base = package[:len(package) - (node.level - 1)]
                target = ".".join(base + (node.module.split(".") if node.module else []))
            else:
                target = node.module or ""
            for alias in node.names:
                sub = f"{target}.{alias.name}"
                is_module = (PACKAGE_DIR.parent / Path(*sub.split("."))).is_dir() or \
                    (PACKAGE_DIR.parent / Path(*sub.split("."))).with_suffix(".py").is_file()
                found.append((node.lineno, sub if is_module else target))
    return [(line, name) for line, name in dict.fromkeys(found)  # once per statement
            if name == PACKAGE or name.startswith(PACKAGE + ".")]


def violations() -> list[tuple[str, int, str, str]]:
    """``(importer, line, imported, "importer layer -> imported layer")`` of every upward
    import in the package."""
    out = []
    for path in sorted(PACKAGE_DIR.rglob("*.py")):
        module = module_name(path)
        own = layer_of(module)
        for line, name in imported_modules(path.read_text(encoding="utf-8"), module,
                                           path.name == "__init__.py"):
            if RANK[layer_of(name)] > RANK[own]:
                out.append((module, line, name, f"{own} -> {layer_of(name)}"))
    return out


def test_every_module_has_a_layer():
    for path in PACKAGE_DIR.rglob("*.py"):
        layer_of(module_name(path))


def test_no_module_imports_a_layer_above_its_own():
    new = [f"{m}:{line} imports {name} ({how})" for m, line, name, how in violations()
           if (m, name) not in ALLOWED]
    assert not new, "imports of a higher layer:\n" + "\n".join(new)


def test_allow_list_is_current():
    current = {(m, name) for m, _, name, _ in violations()}
    assert not set(ALLOWED) - current, "no longer violations: remove them from ALLOWED"


def entry_points() -> list[Path]:
    return sorted(p for p in PACKAGE_DIR.rglob("*.py")
                  if is_entry_point(module_name(p)) and p.name != "__init__.py")


def test_the_entry_points_are_shims_of_the_cli_layer():
    """Every ``python -m`` target is at most four statements (a docstring aside) that import
    from ``ltl_torchrl.cli`` only, and its ``__main__`` block calls that module's ``main`` (or
    the app's ``cli``)."""
    paths = entry_points()
    assert {module_name(p) for p in paths} >= {
        f"{PACKAGE}.{m}" for m in ("trainer.__main__", "data.__main__", "eval.__main__",
                                   "collectors.__main__", "parse")}
    for path in paths:
        module = module_name(path)
        tree = ast.parse(path.read_text(encoding="utf-8"))
        body = [n for n in tree.body if not (isinstance(n, ast.Expr)
                                            and isinstance(n.value, ast.Constant))]
        assert len(body) <= 4, f"{module}: {len(body)} statements, not a shim"
        targets = {name for _, name in imported_modules(path.read_text(encoding="utf-8"),
                                                         module, False)}
        assert targets and all(t.startswith(f"{PACKAGE}.cli.") for t in targets), (module,
                                                                                   targets)
        [guard] = [n for n in body if isinstance(n, ast.If)]
        calls = {n.func.id for n in ast.walk(guard) if isinstance(n, ast.Call)
                 and isinstance(n.func, ast.Name)}
        assert calls & {"main", "cli"}, module


def test_no_library_module_is_an_entry_point():
    """Only the entry points (and the cli layer, whose modules are imported by them) are run:
    no library module has an ``if __name__ == "__main__":`` block."""
    found = []
    for path in sorted(PACKAGE_DIR.rglob("*.py")):
        module = module_name(path)
        if is_entry_point(module):
            continue
        for node in ast.parse(path.read_text(encoding="utf-8")).body:
            if isinstance(node, ast.If) and "__main__" in ast.unparse(node.test):
                found.append(module)
    assert not found, f"entry points outside the shims: {found}"


def test_the_launcher_package_is_its_entry_point_only():
    """``ltl_torchrl/trainer/`` holds the ``__main__`` shim and an ``__init__`` that is one
    docstring (no imports, no re-exports): the training library is ``ltl_torchrl.train``."""
    launcher = PACKAGE_DIR / "trainer"
    assert sorted(p.name for p in launcher.glob("*.py")) == ["__init__.py", "__main__.py"]
    body = ast.parse((launcher / "__init__.py").read_text(encoding="utf-8")).body
    assert len(body) == 1 and isinstance(body[0], ast.Expr) and isinstance(
        body[0].value, ast.Constant), "trainer/__init__.py must be a docstring only"


def sibling_imports(graph: dict[str, set[str]]) -> list[str]:
    """``importer -> imported`` for every import between two of :data:`SIBLINGS`."""
    def sibling(module: str) -> str | None:
        return next((s for s in SIBLINGS if module == s or module.startswith(s + ".")), None)

    return [f"{m} -> {name}" for m, names in sorted(graph.items()) for name in sorted(names)
            if sibling(m) and sibling(name) and sibling(m) != sibling(name)]


def test_the_planner_and_parser_training_import_neither_each_other():
    assert sibling_imports(import_graph()) == []
    assert sibling_imports({f"{PACKAGE}.train.parser.weak": {f"{PACKAGE}.train.planner.utils",
                                                             f"{PACKAGE}.train.common"}}) == [
        f"{PACKAGE}.train.parser.weak -> {PACKAGE}.train.planner.utils"]


def test_runtime_imports_no_other_layer():
    path = PACKAGE_DIR / "runtime.py"
    assert imported_modules(path.read_text(encoding="utf-8"), f"{PACKAGE}.runtime", False) == []


@pytest.mark.parametrize("source, module, expected", [
    ("from ltl_torchrl.train.checkpoint import x", "ltl_torchrl.models.parser",
     ["ltl_torchrl.train.checkpoint"]),
    ("def f():\n    from ..train import common\n", "ltl_torchrl.eval.report",
     ["ltl_torchrl.train.common"]),
    ("from . import planner", "ltl_torchrl.models", ["ltl_torchrl.models.planner"]),
    ("from .planner import load_planner", "ltl_torchrl.models", ["ltl_torchrl.models.planner"]),
    ("import ltl_torchrl.runtime as rt\nimport torch", "ltl_torchrl.ltl.formula",
     ["ltl_torchrl.runtime"]),
    ("from ltl_torchrl import Parser, train", "ltl_torchrl.envs.craft",
     ["ltl_torchrl", "ltl_torchrl.train"]),
    ("from ..common import setup", "ltl_torchrl.train.parser.weak", ["ltl_torchrl.train.common"]),
])
def test_imports_are_resolved(source, module, expected):
    is_package = (PACKAGE_DIR.parent / Path(*module.split("."))).is_dir()
    assert [name for _, name in imported_modules(source, module, is_package)] == expected


def test_an_upward_import_is_caught():
    """The check itself: a lower layer's function-level import of the training library is
    upward."""
    [(_, name)] = imported_modules("def f():\n    from ..train.common import setup\n",
                                   "ltl_torchrl.models.planner", False)
    assert RANK[layer_of(name)] > RANK[layer_of("ltl_torchrl.models.planner")]


def test_the_layers_at_the_top():
    """``... → collectors → train → api → cli → entry points``: a library layer importing
    the cli is upward, an entry point importing it is not; the launcher package is the top."""
    assert layer_of("ltl_torchrl.cli.pipeline") == "cli"
    for entry in ("ltl_torchrl.trainer.__main__", "ltl_torchrl.trainer",
                  "ltl_torchrl.eval.__main__", "ltl_torchrl.data.__main__", "ltl_torchrl.parse",
                  "ltl_torchrl"):
        assert layer_of(entry) == "top", entry
    assert layer_of("ltl_torchrl.train.planner.pretrain") == "train"
    assert layer_of("ltl_torchrl.train.parser.weak") == "train"
    assert RANK["collectors"] < RANK["train"] < RANK["api"] < RANK["cli"] < RANK["top"]
    [(_, name)] = imported_modules("from ltl_torchrl.cli.stages import run_stage\n",
                                   "ltl_torchrl.train.parser.stage", False)
    assert RANK[layer_of(name)] > RANK[layer_of("ltl_torchrl.train.parser.stage")]


def test_no_private_name_is_imported_across_modules():
    """A leading underscore means "this module only": ``from ltl_torchrl.x import _y`` anywhere
    in the package, its scripts or its benchmarks is a violation (a package's ``__init__``
    re-exporting its own is not)."""
    found = []
    root = PACKAGE_DIR.parent
    paths = [*PACKAGE_DIR.rglob("*.py"), *(root / "scripts").glob("*.py"),
             *(root / "benchmarks").glob("*.py")]
    for path in sorted(paths):
        for node in ast.walk(ast.parse(path.read_text(encoding="utf-8"))):
            if isinstance(node, ast.ImportFrom) and (node.level or (node.module or "")
                                                     .startswith(PACKAGE)):
                found += [f"{path.relative_to(root)}:{node.lineno} imports {a.name}"
                          for a in node.names
                          if a.name.startswith("_") and not a.name.startswith("__")]
    assert not found, "private names imported across modules:\n" + "\n".join(found)


def import_graph() -> dict[str, set[str]]:
    """``module -> the package modules it imports`` (module level or inside a function; a
    package's ``__init__`` re-exporting its own modules is left out: that is how it is read)."""
    graph: dict[str, set[str]] = {}
    for path in sorted(PACKAGE_DIR.rglob("*.py")):
        module = module_name(path)
        own = path.name == "__init__.py"
        graph[module] = {name for _, name in imported_modules(
            path.read_text(encoding="utf-8"), module, own)
            if name != module and not (own and name.startswith(module + "."))}
    return graph


def cycles(graph: dict[str, set[str]]) -> list[list[str]]:
    """The strongly connected components with more than one module (Tarjan)."""
    index: dict[str, int] = {}
    low: dict[str, int] = {}
    stack: list[str] = []
    out: list[list[str]] = []

    def visit(v: str) -> None:
        index[v] = low[v] = len(index)
        stack.append(v)
        for w in graph.get(v, ()):
            if w not in index:
                visit(w)
                low[v] = min(low[v], low[w])
            elif w in stack:
                low[v] = min(low[v], index[w])
        if low[v] == index[v]:
            comp = []
            while True:
                w = stack.pop()
                comp.append(w)
                if w == v:
                    break
            if len(comp) > 1:
                out.append(sorted(comp))

    for v in sorted(graph):
        if v not in index:
            visit(v)
    return out


def test_no_import_cycles():
    assert cycles(import_graph()) == []


def test_a_cycle_is_caught():
    assert cycles({"a": {"b"}, "b": {"c"}, "c": {"a"}, "d": {"a"}}) == [["a", "b", "c"]]
    assert cycles({"a": {"b"}, "b": {"a"}, "c": {"c"}}) == [["a", "b"]]  # a self-import is none
