"""The package's layout: one folder per stage, imports only point down, no cycles, small modules."""

from __future__ import annotations

import ast
from pathlib import Path

from conftest import REPO

PACKAGE = REPO / "calibrate"
#: a folder's rank: a module may import its own folder and folders of a lower rank only
#: (paths.py: the checks of file kinds and places that kinematics (robot files) and io (sessions,
#: captures) both need, so it ranks below both, beside errors.py; documents.py: the parsers of TOML and JSON
#: documents every reader shares, beside it; names.py: the nearest-name hints both give)
RANK = {"errors": 0, "version": 0, "paths": 0, "documents": 0, "names": 0, "lazy": 0, "parallel": 0, "kinematics": 1, "io": 2, "estimation": 2, "ik": 2, "arm": 3, "hand": 3,
        "observe": 4, "simulate": 5, "plan": 6, "__init__": 7, "__main__": 7}
MAX_LINES = 620  # "no module over ~600 lines"


def _module_name(path: Path) -> str:
    parts = list(path.relative_to(REPO).with_suffix("").parts)
    if parts[-1] == "__init__":
        parts = parts[:-1]
    return ".".join(parts)


def _imports(path: Path) -> set[str]:
    """Every calibrate module a file imports, at module level or inside functions."""
    tree = ast.parse(path.read_text(encoding="utf-8"))
    package = _module_name(path).split(".") if path.name == "__init__.py" else _module_name(path).split(".")[:-1]
    found = set()
    for node in ast.walk(tree):
        if isinstance(node, ast.Import):
            found |= {alias.name for alias in node.names if alias.name.split(".")[0] == "calibrate"}
        elif isinstance(node, ast.ImportFrom):
            if node.level:
                base = package[:len(package) - node.level + 1]
                target = ".".join(base + ([node.module] if node.module else []))
            else:
                target = node.module or ""
            if target.split(".")[0] != "calibrate":
                continue
            found.add(target)
            for alias in node.names:  # "from .. import version" names a module
                if (REPO / Path(*target.split("."), alias.name)).with_suffix(".py").is_file() or \
                        (REPO / Path(*target.split("."), alias.name) / "__init__.py").is_file():
                    found.add(f"{target}.{alias.name}")
    return found


def _graph() -> dict[str, set[str]]:
    return {_module_name(path): _imports(path) for path in PACKAGE.rglob("*.py")}


def _stage(module: str) -> str:
    parts = module.split(".")
    return "__init__" if len(parts) == 1 else parts[1]


def _upward(graph: dict[str, set[str]]) -> list[str]:
    upward = []
    for module, imports in graph.items():
        stage = _stage(module)
        for target in imports:
            other = _stage(target)
            if other == stage and stage not in ("__init__",):
                continue
            if target == "calibrate" and stage != "__init__":
                upward.append(f"{module} imports the package root")
            elif RANK[other] >= RANK[stage] and not (stage == "__init__" and other != "__init__"):
                upward.append(f"{module} ({stage}, rank {RANK[stage]}) imports {target} ({other}, rank {RANK[other]})")
    return sorted(upward)


def _cycles(graph: dict[str, set[str]]) -> list[list[str]]:
    index, low, stack, on_stack, cycles, counter = {}, {}, [], set(), [], [0]

    def visit(node):  # Tarjan's strongly connected components
        index[node] = low[node] = counter[0]
        counter[0] += 1
        stack.append(node)
        on_stack.add(node)
        for target in graph.get(node, ()):
            if target not in graph:
                continue
            if target not in index:
                visit(target)
                low[node] = min(low[node], low[target])
            elif target in on_stack:
                low[node] = min(low[node], index[target])
        if low[node] == index[node]:
            component = []
            while True:
                member = stack.pop()
                on_stack.discard(member)
                component.append(member)
                if member == node:
                    break
            if len(component) > 1 or node in graph.get(node, ()):
                cycles.append(sorted(component))

    for node in graph:
        if node not in index:
            visit(node)
    return cycles


def test_imports_only_point_down():
    upward = _upward(_graph())
    assert not upward, "\n".join(upward)


def test_no_import_cycles():
    cycles = _cycles(_graph())
    assert not cycles, cycles


def test_the_checks_see_an_upward_import_and_a_cycle():
    """The checks can fail: an estimation module importing the arm, peers importing each other, a cycle."""
    graph = {"calibrate.estimation.axis": {"calibrate.arm.pipeline"}, "calibrate.arm.pipeline": {"calibrate.hand.fit"},
             "calibrate.hand.fit": {"calibrate.arm.refine"}, "calibrate.arm.refine": {"calibrate.arm.pipeline"}}
    assert len(_upward(graph)) == 3
    assert _cycles(graph) == [["calibrate.arm.pipeline", "calibrate.arm.refine", "calibrate.hand.fit"]]


def test_relative_imports_are_resolved():
    """Module-level and function-level relative imports both count."""
    assert {"calibrate.kinematics.geometry", "calibrate.estimation.circle"} <= _imports(PACKAGE / "estimation" / "axis.py")
    assert "calibrate.arm.refine" in _imports(PACKAGE / "arm" / "assemble.py")  # imported inside a function


def test_no_module_is_over_600_lines():
    long = {str(path.relative_to(REPO)): n for path in PACKAGE.rglob("*.py")
            if (n := len(path.read_text(encoding="utf-8").splitlines())) > MAX_LINES}
    assert not long, long


def test_no_click_inside_the_library():
    users = [str(path.relative_to(REPO)) for path in PACKAGE.rglob("*.py")
             if "click" in {name.split(".")[0] for name in _imports_any(path)}]
    assert not users, users


def _imports_any(path: Path) -> set[str]:
    tree = ast.parse(path.read_text(encoding="utf-8"))
    names = set()
    for node in ast.walk(tree):
        if isinstance(node, ast.Import):
            names |= {alias.name for alias in node.names}
        elif isinstance(node, ast.ImportFrom) and not node.level and node.module:
            names.add(node.module)
    return names
