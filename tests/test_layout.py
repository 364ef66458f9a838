"""The package layout's promises (README, "Package layout"): no import cycle between modules, lazy
imports included, and nothing outside ``twitchfit.model`` names a parameter of the paper's
cascade."""
from __future__ import annotations

import ast
import re
from pathlib import Path

import twitchfit

PACKAGE = Path(twitchfit.__file__).parent
#: The cascade's own commands (``simulate``, ``mechanics``): about the paper's model by name.
CASCADE_COMMANDS = PACKAGE / "cli" / "model.py"


def _modules() -> dict[str, Path]:
    out = {}
    for path in sorted(PACKAGE.rglob("*.py")):
        parts = ["twitchfit", *path.relative_to(PACKAGE).with_suffix("").parts]
        if parts[-1] == "__init__":
            parts = parts[:-1]
        out[".".join(parts)] = path
    return out


def _import_graph() -> dict[str, set[str]]:
    """Module -> the twitchfit modules it imports anywhere in its body (lazy imports included)."""
    modules = _modules()
    graph = {name: set() for name in modules}
    for name, path in modules.items():
        package = name.split(".") if path.name == "__init__.py" else name.split(".")[:-1]
        for node in ast.walk(ast.parse(path.read_text())):
            if isinstance(node, ast.ImportFrom):
                if node.level:
                    base = package[:len(package) - node.level + 1]
                    target = ".".join(base + ([node.module] if node.module else []))
                elif (node.module or "").startswith("twitchfit"):
                    target = node.module
                else:
                    continue
                for alias in node.names:
                    candidate = f"{target}.{alias.name}"
                    imported = candidate if candidate in modules else target
                    if imported in modules and imported != name:
                        graph[name].add(imported)
            elif isinstance(node, ast.Import):
                for alias in node.names:
                    if alias.name in modules and alias.name != name:
                        graph[name].add(alias.name)
    return graph


def _cycles(graph: dict[str, set[str]]) -> list[list[str]]:
    """Strongly connected components with more than one module (Tarjan)."""
    index, low, stack, on_stack, found = {}, {}, [], set(), []

    def visit(node):
        index[node] = low[node] = len(index)
        stack.append(node)
        on_stack.add(node)
        for other in graph[node]:
            if other not in index:
                visit(other)
                low[node] = min(low[node], low[other])
            elif other in on_stack:
                low[node] = min(low[node], index[other])
        if low[node] == index[node]:
            component = []
            while True:
                other = stack.pop()
                on_stack.discard(other)
                component.append(other)
                if other == node:
                    break
            if len(component) > 1:
                found.append(sorted(component))

    for node in graph:
        if node not in index:
            visit(node)
    return found


def test_no_import_cycle_between_modules():
    assert _cycles(_import_graph()) == []


def test_every_relative_import_names_a_module():
    """A relative import (lazy ones too, which only fail when run) names a module of the package."""
    modules = _modules()
    missing = []
    for name, path in modules.items():
        package = name.split(".") if path.name == "__init__.py" else name.split(".")[:-1]
        for node in ast.walk(ast.parse(path.read_text())):
            if isinstance(node, ast.ImportFrom) and node.level:
                base = package[:len(package) - node.level + 1]
                target = ".".join(base + ([node.module] if node.module else []))
                names = [f"{target}.{alias.name}" for alias in node.names]
                if target not in modules and not any(n in modules for n in names):
                    missing.append(f"{path.relative_to(PACKAGE)}:{node.lineno}: {target}")
    assert missing == []


def test_the_cycle_finder_finds_a_cycle():
    """The check has power: a graph with a cycle is reported."""
    assert _cycles({"a": {"b"}, "b": {"c"}, "c": {"a"}, "d": {"a"}}) == [["a", "b", "c"]]


def test_only_the_model_names_the_cascades_parameters():
    """Outside model/, no code (docstrings aside) names k1, k2, k3, k1_star or k2_star: a second
    model needs no edit there. The generators of the shipped data (``twitchfit.data``, in an
    installed package) are exempt: like a spec, they name the true values of the model they
    simulate."""
    pattern = re.compile(r"\bk[123](_star)?\b")
    found = []
    for path in _modules().values():
        if path.relative_to(PACKAGE).parts[0] in ("model", "data") or path == CASCADE_COMMANDS:
            continue
        tree = ast.parse(path.read_text())
        docstrings = {id(node.body[0].value) for node in ast.walk(tree)
                      if isinstance(node, (ast.Module, ast.ClassDef, ast.FunctionDef,
                                           ast.AsyncFunctionDef)) and ast.get_docstring(node)}
        for node in ast.walk(tree):
            text = None
            if isinstance(node, ast.Constant) and isinstance(node.value, str):
                text = None if id(node) in docstrings else node.value
            elif isinstance(node, ast.Name):
                text = node.id
            if text and pattern.search(text):
                found.append(f"{path.relative_to(PACKAGE)}:{node.lineno}")
    assert found == []


def test_every_subpackage_is_installed():
    """pyproject.toml lists every package of src/twitchfit (a package missing from the list is
    left out of a non-editable install, as CI's, while an editable one still finds it)."""
    import tomllib

    root = Path(__file__).resolve().parents[1]
    listed = set(tomllib.loads((root / "pyproject.toml").read_text())["tool"]["setuptools"]
                 ["packages"])
    found = {".".join(path.parent.relative_to(root / "src").parts)
             for path in (root / "src" / "twitchfit").rglob("__init__.py")}
    assert found - listed == set()
