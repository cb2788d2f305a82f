"""The package's structure: no import cycle, imports at the top of modules, the layer contract
written in pyproject.toml kept, and the flat layout's module names still importable."""

import ast
import importlib
import pathlib
import subprocess
import sys
import tomllib

import grimp
import pytest

from pitchlab.moved import MOVED

PACKAGE = pathlib.Path(__file__).resolve().parents[1] / "pitchlab"
PYPROJECT = PACKAGE.parent / "pyproject.toml"
MAX_INNER_IMPORTS = 25
REASON_WORDS = ("optional", "start-up")


def _cycles(graph) -> list[list[str]]:
    """Strongly connected components of more than one module (Tarjan, iterative)."""
    index, low, on_stack, stack, out = {}, {}, set(), [], []
    counter = [0]
    for root in sorted(graph.modules):
        if root in index:
            continue
        work = [(root, iter(sorted(graph.find_modules_directly_imported_by(root))))]
        index[root] = low[root] = counter[0]
        counter[0] += 1
        stack.append(root)
        on_stack.add(root)
        while work:
            node, children = work[-1]
            for child in children:
                if child not in index:
                    index[child] = low[child] = counter[0]
                    counter[0] += 1
                    stack.append(child)
                    on_stack.add(child)
                    work.append((child, iter(sorted(graph.find_modules_directly_imported_by(child)))))
                    break
                if child in on_stack:
                    low[node] = min(low[node], index[child])
            else:
                work.pop()
                if work:
                    low[work[-1][0]] = min(low[work[-1][0]], low[node])
                if low[node] == index[node]:
                    component = []
                    while True:
                        m = stack.pop()
                        on_stack.discard(m)
                        component.append(m)
                        if m == node:
                            break
                    if len(component) > 1:
                        out.append(sorted(component))
    return out


def test_the_cycle_finder_finds_a_cycle():
    class Graph:
        modules = {"a", "b", "c", "d"}
        edges = {"a": {"b"}, "b": {"c"}, "c": {"a"}, "d": {"a"}}

        def find_modules_directly_imported_by(self, m):
            return self.edges.get(m, set())

    assert _cycles(Graph()) == [["a", "b", "c"]]


def test_no_import_cycle_in_pitchlab():
    graph = grimp.build_graph("pitchlab", include_external_packages=False)
    assert _cycles(graph) == []


def _inner_imports():
    """(file, line, source) of every pitchlab import written inside a function."""
    found = []
    for path in sorted(PACKAGE.rglob("*.py")):
        text = path.read_text()
        lines = text.splitlines()

        def walk(node, in_function):
            for child in ast.iter_child_nodes(node):
                inside = in_function or isinstance(child, (ast.FunctionDef, ast.AsyncFunctionDef))
                ours = ((isinstance(child, ast.ImportFrom) and (child.level or (child.module or "").startswith("pitchlab")))
                        or (isinstance(child, ast.Import) and any(a.name.startswith("pitchlab") for a in child.names)))
                if inside and ours:
                    found.append((path.relative_to(PACKAGE.parent), child.lineno,
                                  " ".join(lines[child.lineno - 1:child.end_lineno])))
                walk(child, inside)

        walk(ast.parse(text), False)
    return found


def test_imports_sit_at_the_top_of_modules_unless_a_comment_says_why():
    inner = _inner_imports()
    assert len(inner) <= MAX_INNER_IMPORTS, inner
    unexplained = [f"{f}:{n}: {src}" for f, n, src in inner if not any(w in src for w in REASON_WORDS)]
    assert unexplained == []


def test_the_layer_contract_names_every_subpackage():
    config = tomllib.loads(PYPROJECT.read_text())["tool"]["importlinter"]
    layers = next(c for c in config["contracts"] if c["type"] == "layers")
    named = {part.strip() for layer in layers["layers"] for part in layer.split("|")}
    subpackages = {p.parent.name for p in PACKAGE.glob("*/__init__.py")} - {"_bundled"}  # data, no code
    modules = {p.stem for p in PACKAGE.glob("*.py")} - {"__init__", "__main__", "moved"}
    assert named == subpackages | modules
    assert not layers.get("ignore_imports"), "an ignored import needs its reason in a comment here"


@pytest.mark.skipif(not any((pathlib.Path(sys.executable).parent / n).exists() for n in ("lint-imports",)),
                    reason="import-linter is not installed beside this Python")
def test_lint_imports_keeps_every_contract():
    result = subprocess.run([str(pathlib.Path(sys.executable).parent / "lint-imports"), "--config", str(PYPROJECT)],
                            cwd=PACKAGE.parent, capture_output=True, text=True, timeout=300)
    assert result.returncode == 0, result.stdout[-3000:]


@pytest.mark.parametrize("old", sorted(MOVED))
def test_an_old_module_name_is_the_module_it_moved_to(old):
    assert importlib.import_module(old) is importlib.import_module(MOVED[old])
