"""The project's modules import one another in one direction only: no import cycle (an import
inside a function counts, as does one under `TYPE_CHECKING`), and corner_env below policies below
training."""

from __future__ import annotations

import ast
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parents[1]
PACKAGES = ("corner_env", "policies", "training")


def module_name(path: Path) -> str:
    parts = list(path.relative_to(ROOT).with_suffix("").parts)
    return ".".join(parts[:-1] if parts[-1] == "__init__" else parts)


MODULES = {module_name(p): p for package in PACKAGES for p in (ROOT / package).rglob("*.py")}


def imported(name: str, path: Path) -> set[str]:
    """The project's modules that the module `name` (at `path`) imports, anywhere in it: an
    import of a name from a package counts as one of its submodule where there is one of that
    name, else of the package."""
    found = set()
    package = name.split(".") if path.name == "__init__.py" else name.split(".")[:-1]
    for node in ast.walk(ast.parse(path.read_text(), str(path))):
        if isinstance(node, ast.Import):
            targets = [alias.name for alias in node.names]
        elif isinstance(node, ast.ImportFrom):
            base = node.module or ""
            if node.level:  # relative: from the module's package, up level - 1
                base = ".".join([*package[: len(package) - node.level + 1], *filter(None, [base])])
            targets = [
                f"{base}.{alias.name}" if f"{base}.{alias.name}" in MODULES else base
                for alias in node.names
            ]
        else:
            continue
        for target in targets:
            while target and target not in MODULES:  # `import a.b.c` of a name inside a.b
                target = target.rpartition(".")[0]
            if target and target != name:
                found.add(target)
    return found


GRAPH = {name: imported(name, path) for name, path in MODULES.items()}


def cycles(graph: dict[str, set[str]]) -> list[list[str]]:
    """The strongly connected components of more than one module (Tarjan's algorithm)."""
    index: dict[str, int] = {}
    low: dict[str, int] = {}
    stack: list[str] = []
    found = []

    def visit(node: str) -> None:
        index[node] = low[node] = len(index)
        stack.append(node)
        for other in sorted(graph[node]):
            if other not in index:
                visit(other)
                low[node] = min(low[node], low[other])
            elif other in stack:
                low[node] = min(low[node], index[other])
        if low[node] == index[node]:
            component = []
            while True:
                other = stack.pop()
                component.append(other)
                if other == node:
                    break
            if len(component) > 1:
                found.append(sorted(component))

    for node in sorted(graph):
        if node not in index:
            visit(node)
    return found


def test_the_cycle_finder_finds_a_cycle_through_three_modules_and_not_a_chain() -> None:
    assert cycles({"a": {"b"}, "b": {"c"}, "c": {"a"}, "d": {"a"}}) == [["a", "b", "c"]]
    assert cycles({"a": {"b"}, "b": {"c"}, "c": set()}) == []


def test_the_graph_sees_imports_inside_functions_and_of_submodules() -> None:
    # training.players.registry imports the RLlib players inside its functions (torch), and
    # training.figures imports `from training.evaluation import plots`, a submodule by name.
    assert "training.rllib.players" in GRAPH["training.players.registry"]
    assert "training.evaluation.plots" in GRAPH["training.figures"]


@pytest.mark.parametrize(
    "package",
    [
        "corner_env",
        "policies",
        "training",
    ],
)
def test_no_import_cycle_among_a_packages_modules(package: str) -> None:
    inside = {n: {m for m in e if m.split(".")[0] == package} for n, e in GRAPH.items()}
    found = [c for c in cycles(inside) if c[0].split(".")[0] == package]
    assert found == []


def test_no_import_cycle_across_the_packages() -> None:
    # Within a package a cycle is the parametrized test's; here only cycles that cross packages.
    found = [c for c in cycles(GRAPH) if len({m.split(".")[0] for m in c}) > 1]
    assert found == []


@pytest.mark.parametrize(
    ("package", "below"), [("corner_env", ("policies", "training")), ("policies", ("training",))]
)
def test_a_package_imports_none_above_it(package: str, below: tuple[str, ...]) -> None:
    upward = {
        (name, target)
        for name, targets in GRAPH.items()
        if name.split(".")[0] == package
        for target in targets
        if target.split(".")[0] in below
    }
    assert upward == set()
