"""The house's layers, read from the sources (every import, also those inside functions): the shared
package at the ground imports neither model nor the studies, the two models do not import each
other, neither the shared package nor the KED model has an import circle, and the Python side of
the compiled KED kernel imports no model code."""
import ast
import sys
from pathlib import Path

import pytest

from studies.runner import SOURCES as ROOT  # the packages' folder (a checkout or site-packages)

PACKAGES = ("planar_robot", "ked_method", "reference_exudyn", "studies", "flex3rrr")


def is_module(name: str) -> bool:
    """Whether the dotted project name is a module or package of the checkout (not a name in one)."""
    path = ROOT.joinpath(*name.split("."))
    return path.is_dir() or any(path.parent.glob(f"{path.name}.*"))


def imports(package: str) -> dict[str, set[str]]:
    """module -> the project modules it imports (anywhere in its source). `from pkg import mod`
    imports the module pkg.mod, not pkg's own names: it counts pkg only for a name that is not
    one of its modules."""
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
                names = [f"{base}.{a.name}" for a in node.names]
                if not all(is_module(n) for n in names):
                    names.append(base)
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


def test_the_ked_package_has_no_import_circle():
    assert cycle(imports("ked_method")) is None


def test_the_compiled_kernel_imports_no_model_code():
    """ked_method.kernel gets the built model's constant data and arrays from its caller: it imports
    only the standard library, numpy and the compiled loop (ked_method.time_loop)."""
    assert imports("ked_method")["ked_method.kernel"] <= {"ked_method.time_loop"}
    path = ROOT / "ked_method" / "kernel.py"
    for node in ast.walk(ast.parse(path.read_text(), str(path))):
        if isinstance(node, ast.Import):
            tops = {a.name.split(".")[0] for a in node.names}
        elif isinstance(node, ast.ImportFrom) and not node.level:
            tops = {node.module.split(".")[0]}
        elif isinstance(node, ast.ImportFrom):
            assert (node.module, [a.name for a in node.names]) in ((None, ["time_loop"]), ("time_loop", None))
            continue
        else:
            continue
        assert tops <= set(sys.stdlib_module_names) | {"numpy"}, tops


def test_the_circle_finder_finds_a_circle():
    assert cycle({"a": {"b"}, "b": {"c"}, "c": {"a"}}) == ["a", "b", "c", "a"]
    assert cycle({"a": {"b"}, "b": set()}) is None
