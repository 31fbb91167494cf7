"""The direction of imports (docs/architecture.md), read from the source: ``curiosity`` never
imports ``vqa``, the modules of ``curiosity`` import each other without a cycle, and no module
imports another's private names.

Imports inside functions count (a function-local import can hide a cycle, it does not break
one). Imports under ``if TYPE_CHECKING:`` never run, so they do not count as imports of
``vqa`` or of private names; they do count for cycles (two modules that need each other's
types are one concept split in two, and a type-only import is the first step of a run-time
cycle).
"""

from __future__ import annotations

import ast
from collections.abc import Iterator
from dataclasses import dataclass
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]


@dataclass(frozen=True)
class Import:
    """One name an ``import`` statement of a module brings in."""

    module: str
    """The importing module."""
    target: str
    """The module imported (for ``from P import name``: ``P.name`` when that is a module)."""
    name: str | None
    """The name taken from ``target`` (None: the module itself)."""
    line: int


def _modules(package: str) -> dict[str, Path]:
    found = {}
    for path in sorted((ROOT / package).rglob("*.py")):
        parts = list(path.relative_to(ROOT).with_suffix("").parts)
        if parts[-1] == "__init__":
            parts.pop()
        found[".".join(parts)] = path
    return found


def _is_type_checking(node: ast.If) -> bool:
    test = node.test
    return (isinstance(test, ast.Name) and test.id == "TYPE_CHECKING") or (
        isinstance(test, ast.Attribute) and test.attr == "TYPE_CHECKING"
    )


def _import_nodes(
    tree: ast.AST, type_checking: bool = False
) -> Iterator[ast.Import | ast.ImportFrom]:
    """Every import statement that can run (any depth), less ``if TYPE_CHECKING:`` blocks
    (with ``type_checking``: every import statement)."""
    for node in ast.iter_child_nodes(tree):
        if isinstance(node, ast.If) and _is_type_checking(node) and not type_checking:
            yield from (n for child in node.orelse for n in _import_nodes(child))
            continue
        if isinstance(node, (ast.Import, ast.ImportFrom)):
            yield node
        yield from _import_nodes(node, type_checking)


def _package_of(module: str, path: Path) -> str:
    return module if path.name == "__init__.py" else module.rpartition(".")[0]


def _imports(
    module: str, path: Path, known: dict[str, Path], type_checking: bool = False
) -> Iterator[Import]:
    tree = ast.parse(path.read_text(), filename=str(path))
    for node in _import_nodes(tree, type_checking):
        if isinstance(node, ast.Import):
            for alias in node.names:
                yield Import(module, alias.name, None, node.lineno)
            continue
        base = node.module or ""
        if node.level:  # relative: resolved against the importing module's package
            package = _package_of(module, path).split(".")
            base = ".".join([*package[: len(package) - node.level + 1], *filter(None, [base])])
        for alias in node.names:
            submodule = f"{base}.{alias.name}"
            if submodule in known:
                yield Import(module, submodule, None, node.lineno)
            else:
                yield Import(module, base, alias.name, node.lineno)


def _graph(package: str, type_checking: bool = False) -> dict[str, set[str]]:
    """Module -> the modules of ``package`` it imports (its own ancestors left out: they are
    always imported before it); with ``type_checking`` also those it imports for types only."""
    known = _modules(package)
    graph: dict[str, set[str]] = {m: set() for m in known}
    for module, path in known.items():
        for imp in _imports(module, path, known, type_checking):
            target = imp.target
            while target and target not in known:
                target = target.rpartition(".")[0]
            if target and target != module and not module.startswith(target + "."):
                graph[module].add(target)
    return graph


def _cycles(graph: dict[str, set[str]]) -> list[list[str]]:
    """The strongly connected components of more than one module (Tarjan)."""
    index: dict[str, int] = {}
    low: dict[str, int] = {}
    stack: list[str] = []
    on_stack: set[str] = set()
    found: list[list[str]] = []

    def visit(node: str) -> None:
        index[node] = low[node] = len(index)
        stack.append(node)
        on_stack.add(node)
        for nxt in sorted(graph[node]):
            if nxt not in index:
                visit(nxt)
                low[node] = min(low[node], low[nxt])
            elif nxt in on_stack:
                low[node] = min(low[node], index[nxt])
        if low[node] == index[node]:
            component = []
            while True:
                top = stack.pop()
                on_stack.discard(top)
                component.append(top)
                if top == node:
                    break
            if len(component) > 1:
                found.append(sorted(component))

    for node in sorted(graph):
        if node not in index:
            visit(node)
    return found


def test_curiosity_never_imports_vqa() -> None:
    known = _modules("curiosity")
    upward = [
        f"{imp.module}:{imp.line} imports {imp.target}"
        for module, path in known.items()
        for imp in _imports(module, path, known)
        if imp.target == "vqa" or imp.target.startswith("vqa.")
    ]
    assert upward == []


def test_only_commands_import_commands() -> None:
    """The commands sit on top: a library module (``curiosity.bench``, ...) imports none of them
    (what a command shares with one lives below both, e.g. ``curiosity.answering``)."""
    upward = [
        f"{imp.module}:{imp.line} imports {imp.target}"
        for package in ("curiosity", "vqa")
        for module, path in _modules(package).items()
        for imp in _imports(module, path, _modules(package))
        if imp.target.startswith("curiosity.commands")
        and module != "curiosity.cli"
        and "commands" not in module.split(".")
    ]
    assert upward == []


def test_no_import_cycle_between_the_modules_of_curiosity() -> None:
    """Not even through imports for type annotations only (``if TYPE_CHECKING:``)."""
    assert _cycles(_graph("curiosity", type_checking=True)) == []


def test_no_private_name_is_imported_from_another_module() -> None:
    known = _modules("curiosity")
    private = [
        f"{imp.module}:{imp.line} imports {imp.target}.{imp.name}"
        for module, path in known.items()
        for imp in _imports(module, path, known)
        if imp.name
        and imp.name.startswith("_")
        and not imp.name.startswith("__")
        and imp.target.split(".")[0] == "curiosity"
    ]
    assert private == []


def test_the_checks_see_a_cycle_and_an_upward_import(tmp_path: Path) -> None:
    """The graph of a hand-made pair of modules importing each other (one of them inside a
    function) has the cycle; a ``TYPE_CHECKING`` import is no run-time import, but it is one
    of the graph the cycle check reads."""
    graph = {"a": {"b"}, "b": {"a"}, "c": {"a"}}
    assert _cycles(graph) == [["a", "b"]]
    source = (
        "from typing import TYPE_CHECKING\n"
        "if TYPE_CHECKING:\n    import vqa.model\n"
        "def f():\n    from vqa import answerer\n"
    )
    (tmp_path / "m.py").write_text(source)
    targets = [i.target for i in _imports("m", tmp_path / "m.py", {})]
    assert targets == ["typing", "vqa"]
    everything = [i.target for i in _imports("m", tmp_path / "m.py", {}, type_checking=True)]
    assert everything == ["typing", "vqa.model", "vqa"]
