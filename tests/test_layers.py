"""The house's layers, read from the sources (every import, also those inside functions): the shared
package at the ground imports neither model nor the studies, the two models do not import each
other, and the shared package has no import circle."""
import ast
from pathlib import Path

import pytest

from studies import ROOT

PACKAGES = ("planar_robot", "ked_method", "reference_exudyn", "studies", "flex3rrr")


def imports(package: str) -> dict[str, set[str]]:
    """module -> the project modules it imports (anywhere in its source)."""
    graph: dict[str, set[str]] = {}
    for path in sorted((ROOT / package).glob("*.py")):
        module = f"{package}.{path.stem}" if path.stem != "__init__" else package
        found: set[str] = set()
        for node in ast.walk(ast.parse(path.read_text(), str(path))):
            if isinstance(node, ast.Import):
                names = [a.name for a in node.names]
            elif isinstance(node, ast.ImportFrom):
                base = node.module or ""
                if node.level:  # relative: from . import x, from .x import y
                    base = ".".join([package] + ([base] if base else []))
                names = [base] + [f"{base}.{a.name}" for a in node.names]
            else:
                continue
            found |= {n for n in names if n.split(".")[0] in PACKAGES}
        graph[module] = found
    return graph


def modules_of(graph: dict[str, set[str]], names: set[str]) -> set[str]:
    return {n for n in names if n in graph}


def cycle(graph: dict[str, set[str]]) -> list[str] | None:
    """One import circle among the modules of `graph`, or None."""
    state: dict[str, int] = {}
    stack: list[str] = []

    def visit(m: str) -> list[str] | None:
        state[m] = 1
        stack.append(m)
        for n in sorted(modules_of(graph, graph[m])):
            if n == m:
                continue
            if state.get(n) == 1:
                return stack[stack.index(n):] + [n]
            if n not in state and (found := visit(n)):
                return found
        state[m] = 2
        stack.pop()
        return None

    for m in sorted(graph):
        if m not in state and (found := visit(m)):
            return found
    return None


def test_the_shared_package_imports_neither_model_nor_the_studies():
    for module, names in imports("planar_robot").items():
        assert not {n for n in names if n.split(".")[0] != "planar_robot"}, module


@pytest.mark.parametrize("model, other", [("ked_method", "reference_exudyn"), ("reference_exudyn", "ked_method")])
def test_the_models_do_not_import_each_other_nor_the_studies(model, other):
    for module, names in imports(model).items():
        assert not {n for n in names if n.split(".")[0] in (other, "studies", "flex3rrr")}, module


def test_the_shared_package_has_no_import_circle():
    assert cycle(imports("planar_robot")) is None


def test_the_circle_finder_finds_a_circle():
    assert cycle({"a": {"b"}, "b": {"c"}, "c": {"a"}}) == ["a", "b", "c", "a"]
    assert cycle({"a": {"b"}, "b": set()}) is None
