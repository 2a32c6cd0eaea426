"""The layers of fesmj (docs/architecture.md), checked on the source of every module, lazy imports
inside functions included: a module imports only modules of its own layer or of the layers below,
the papers' controllers import only the parts, the kernel contract and the errors, and no set of
modules imports itself round a circle. The checker is tested on a planted upward import and a
planted circle, so it can fail."""

from __future__ import annotations

import ast
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parent.parent

#: Where each importable package lives in the repository (the folders installed under ``fesmj.``).
SOURCES = {
    "fesmj": ROOT / "fesmj",
    "fesmj.controllers": ROOT / "controllers",
    "fesmj.scenarios": ROOT / "scenarios",
    "fesmj.models": ROOT / "models",
}

#: The layers, lowest first. A module belongs to the longest prefix listed.
LAYERS = (
    ("fesmj.errors", "fesmj.interrupts", "fesmj.models"),
    ("fesmj.kernel",),
    ("fesmj.rig",),
    ("fesmj.parts",),
    ("fesmj.participant",),
    ("fesmj.engine",),
    ("fesmj.view",),
    ("fesmj.experiment",),
    ("fesmj.fit",),
    ("fesmj.device",),
    ("fesmj.controllers",),
    ("fesmj.scenarios",),
    ("fesmj.envs",),
    ("fesmj.cli", "fesmj"),
)

#: Narrower rules: the only layers these may import (besides themselves).
ONLY = {"fesmj.controllers": ("fesmj.errors", "fesmj.kernel", "fesmj.parts", "fesmj.rig")}


def modules(sources: dict[str, Path]) -> dict[str, Path]:
    """Dotted module name -> file, for every ``.py`` file of the packages."""
    found = {}
    for package, folder in sources.items():
        for path in sorted(folder.rglob("*.py")):
            parts = list(path.relative_to(folder).with_suffix("").parts)
            if parts[-1] == "__init__":
                parts = parts[:-1]
            found[".".join([package, *parts])] = path
    return found


def _type_checking_nodes(tree: ast.AST) -> set[int]:
    """The ids of the import nodes inside ``if TYPE_CHECKING:`` blocks."""
    ids = set()
    for node in ast.walk(tree):
        if isinstance(node, ast.If) and "TYPE_CHECKING" in ast.unparse(node.test):
            ids |= {id(n) for stmt in node.body for n in ast.walk(stmt)}
    return ids


def imports_of(name: str, path: Path, known: set[str], type_only: bool = True) -> set[str]:
    """The modules of ``known`` that ``name`` imports anywhere in its source (top level and inside
    functions; with ``type_only`` also under ``if TYPE_CHECKING``), ``from package import module``
    resolved to the module."""
    package = name if path.name == "__init__.py" else name.rpartition(".")[0]
    found: set[str] = set()
    tree = ast.parse(path.read_text(), str(path))
    skip = set() if type_only else _type_checking_nodes(tree)
    for node in ast.walk(tree):
        if id(node) in skip:
            continue
        if isinstance(node, ast.Import):
            targets = [alias.name for alias in node.names]
        elif isinstance(node, ast.ImportFrom):
            base = node.module or ""
            if node.level:
                anchor = package.split(".")[: len(package.split(".")) - node.level + 1]
                base = ".".join([*anchor, *([base] if base else [])])
            targets = [
                f"{base}.{alias.name}" if f"{base}.{alias.name}" in known else base
                for alias in node.names
            ]
        else:
            continue
        for target in targets:
            while target and target not in known:
                target = target.rpartition(".")[0]
            if target and target != name:
                found.add(target)
    return found


def layer_of(name: str) -> int:
    best, rank = -1, -1
    for i, layer in enumerate(LAYERS):
        for prefix in layer:
            if (name == prefix or name.startswith(prefix + ".")) and len(prefix) > best:
                best, rank = len(prefix), i
    return rank


def prefix_of(name: str) -> str:
    return LAYERS[layer_of(name)][0] if name != "fesmj" else "fesmj"


def upward_imports(graph: dict[str, set[str]]) -> list[str]:
    """Every import that runs to a higher layer, or outside what :data:`ONLY` allows."""
    bad = []
    for name, targets in sorted(graph.items()):
        for target in sorted(targets):
            if layer_of(target) > layer_of(name):
                bad.append(f"{name} -> {target}")
                continue
            allowed = next(
                (v for k, v in ONLY.items() if name == k or name.startswith(k + ".")), None
            )
            own = next(k for k in ONLY if name == k or name.startswith(k + ".")) if allowed else ""
            if allowed and not (
                target.startswith(own)
                or any(target == a or target.startswith(a + ".") for a in allowed)
            ):
                bad.append(f"{name} -> {target} (allowed: {', '.join(allowed)})")
    return bad


def circles(graph: dict[str, set[str]]) -> list[list[str]]:
    """The strongly connected components of more than one module (Tarjan's algorithm)."""
    index: dict[str, int] = {}
    low: dict[str, int] = {}
    stack: list[str] = []
    on_stack: set[str] = set()
    found: list[list[str]] = []

    def visit(v: str) -> None:
        index[v] = low[v] = len(index)
        stack.append(v)
        on_stack.add(v)
        for w in graph.get(v, ()):
            if w not in index:
                visit(w)
                low[v] = min(low[v], low[w])
            elif w in on_stack:
                low[v] = min(low[v], index[w])
        if low[v] == index[v]:
            component = []
            while True:
                w = stack.pop()
                on_stack.discard(w)
                component.append(w)
                if w == v:
                    break
            if len(component) > 1:
                found.append(sorted(component))

    for v in sorted(graph):
        if v not in index:
            visit(v)
    return found


def import_graph(sources: dict[str, Path], type_only: bool = True) -> dict[str, set[str]]:
    """Module -> the modules it imports; ``type_only=False`` leaves out imports made only for type
    annotations (``if TYPE_CHECKING:``), which never run."""
    found = modules(sources)
    known = set(found)
    return {name: imports_of(name, path, known, type_only) for name, path in found.items()}


#: ``fesmj/__init__.py`` gathers the public API from the layers; every module of a package runs
#: its package's ``__init__`` first, so the top package is left out of the circle check (it is
#: the top layer: nothing below may import it, which the layer check sees).
def _without_top(graph: dict[str, set[str]]) -> dict[str, set[str]]:
    return {k: v - {"fesmj"} for k, v in graph.items() if k != "fesmj"}


def test_every_module_has_a_layer():
    assert [name for name in modules(SOURCES) if layer_of(name) < 0] == []


def test_no_import_runs_upward():
    assert upward_imports(import_graph(SOURCES)) == []


def test_no_modules_import_each_other_round_a_circle():
    """At run time; an annotation-only import within one layer (a loop naming the Simulation it
    advances) is no circle, and the layer check above still sees it."""
    assert circles(_without_top(import_graph(SOURCES, type_only=False))) == []


def test_only_the_command_line_names_scenarios_or_controllers():
    graph = import_graph(SOURCES)
    users = sorted(
        n
        for n, targets in graph.items()
        if n.startswith("fesmj.")
        and layer_of(n) < layer_of("fesmj.controllers")
        and any(t.startswith(("fesmj.scenarios", "fesmj.controllers")) for t in targets)
    )
    assert users == []


def _plant(tmp_path: Path, files: dict[str, str]) -> dict[str, Path]:
    for rel, text in files.items():
        path = tmp_path / rel
        path.parent.mkdir(parents=True, exist_ok=True)
        path.write_text(text)
    return {"fesmj": tmp_path / "fesmj"}


@pytest.mark.parametrize("lazy", [False, True])
def test_the_checker_finds_a_planted_upward_import(tmp_path, lazy):
    line = "from fesmj.experiment.trial import run_trial\n"
    body = f"def f():\n    {line}" if lazy else line
    sources = _plant(
        tmp_path,
        {
            "fesmj/__init__.py": "",
            "fesmj/errors.py": "",
            "fesmj/parts/__init__.py": "",
            "fesmj/parts/stimulator.py": "from fesmj.errors import x\n" + body,
            "fesmj/experiment/__init__.py": "",
            "fesmj/experiment/trial.py": "",
        },
    )
    assert upward_imports(import_graph(sources)) == [
        "fesmj.parts.stimulator -> fesmj.experiment.trial"
    ]


def test_the_checker_finds_a_planted_circle_and_a_controller_reaching_past_the_parts(tmp_path):
    sources = _plant(
        tmp_path,
        {
            "fesmj/__init__.py": "",
            "fesmj/engine/__init__.py": "",
            "fesmj/engine/simulation.py": "from fesmj.engine import compiled\n",
            "fesmj/engine/compiled.py": "def f():\n    from fesmj.engine.simulation import S\n",
        },
    )
    assert circles(import_graph(sources)) == [["fesmj.engine.compiled", "fesmj.engine.simulation"]]
    graph = {"fesmj.controllers.pd": {"fesmj.parts.controller", "fesmj.engine.simulation"}}
    assert upward_imports(graph) == [
        "fesmj.controllers.pd -> fesmj.engine.simulation (allowed: fesmj.errors, "
        "fesmj.kernel, fesmj.parts, fesmj.rig)"
    ]
