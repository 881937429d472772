"""The package's imports point one way: no import circle inside mh_mujoco/, no import of tools/.

The graph is read from the source with `ast`, so it holds every import: module level, inside
functions and under `if TYPE_CHECKING:` alike (a circle that only a type hint closes is still a
circle). `from package import name` is an edge to the submodule `package.name` when there is
one, else to the package; the parent packages a dotted import runs are not edges.
"""

from __future__ import annotations

import ast
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parents[1]
PACKAGE = ROOT / "mh_mujoco"


def module_name(path: Path, root: Path) -> str:
    """`mh_mujoco/sim/arena.py` -> `mh_mujoco.sim.arena`; a package's `__init__.py` -> its name."""
    parts = path.relative_to(root).with_suffix("").parts
    return ".".join(parts[:-1] if parts[-1] == "__init__" else parts)


def imports(path: Path, name: str) -> list[tuple[str, tuple[str, ...]]]:
    """Every import of `path` (module `name`) as (module, names): `import a.b` -> ("a.b", ());
    `from X import a, b` -> ("X", ("a", "b")), with relative imports resolved."""
    found: list[tuple[str, tuple[str, ...]]] = []
    package = name.split(".") if path.name == "__init__.py" else name.split(".")[:-1]
    for node in ast.walk(ast.parse(path.read_text(), filename=str(path))):
        if isinstance(node, ast.Import):
            found.extend((alias.name, ()) for alias in node.names)
        elif isinstance(node, ast.ImportFrom):
            source = node.module or ""
            if node.level:
                base = package[: len(package) - node.level + 1]
                source = ".".join(base + ([node.module] if node.module else []))
            found.append((source, tuple(alias.name for alias in node.names)))
    return found


def import_graph(root: Path, package: str = "mh_mujoco") -> dict[str, set[str]]:
    """Module -> the modules of `package` it imports (the .py files under root/package)."""
    files = {module_name(path, root): path for path in sorted((root / package).rglob("*.py"))}
    graph: dict[str, set[str]] = {}
    for name, path in files.items():
        edges = set()
        for source, names in imports(path, name):
            if not names:  # import a.b.c
                edges.add(source)
            for imported in names:  # from X import submodule | from X import function
                edges.add(f"{source}.{imported}" if f"{source}.{imported}" in files else source)
        graph[name] = {edge for edge in edges if edge in files and edge != name}
    return graph


def import_cycles(graph: dict[str, set[str]]) -> list[list[str]]:
    """The strongly connected components of more than one module (Tarjan), each sorted."""
    index: dict[str, int] = {}
    low: dict[str, int] = {}
    stack: list[str] = []
    on_stack: set[str] = set()
    cycles: list[list[str]] = []

    def visit(node: str) -> None:
        index[node] = low[node] = len(index)
        stack.append(node)
        on_stack.add(node)
        for target in sorted(graph.get(node, ())):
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
            if len(component) > 1:
                cycles.append(sorted(component))

    for node in sorted(graph):
        if node not in index:
            visit(node)
    return cycles


def test_no_import_cycle_in_the_package():
    graph = import_graph(ROOT)
    assert "mh_mujoco.sim.arena" in graph and "mh_mujoco.learn.mhddpg" in graph  # it read them
    cycles = import_cycles(graph)
    described = [
        "; ".join(f"{m} -> {sorted(graph[m] & set(cycle))}" for m in cycle) for cycle in cycles
    ]
    assert not cycles, "import circles in mh_mujoco/:\n" + "\n".join(described)


def test_the_package_never_imports_tools():
    offenders = [
        f"{path.relative_to(ROOT)} imports {source}"
        for path in sorted(PACKAGE.rglob("*.py"))
        for source, _ in imports(path, module_name(path, ROOT))
        if source.partition(".")[0] == "tools"
    ]
    assert not offenders, "\n".join(offenders)


@pytest.mark.parametrize(
    ("files", "expected"),
    [
        # a circle closed only under TYPE_CHECKING, as the arena loader and its rules once were
        (
            {
                "a.py": "import typing\nif typing.TYPE_CHECKING:\n    from p.b import B\n",
                "b.py": "from p import c\n",
                "c.py": "def f():\n    from p.a import A\n",
            },
            [["p.a", "p.b", "p.c"]],
        ),
        # relative imports and `from package import submodule`; no circle through the package
        (
            {
                "__init__.py": "",
                "a.py": "from . import b\n",
                "b.py": "from .c import x\n",
                "c.py": "",
            },
            [],
        ),
        ({"a.py": "from .b import x\n", "b.py": "import p.a\n"}, [["p.a", "p.b"]]),
    ],
)
def test_the_check_finds_circles(tmp_path, files, expected):
    for name, text in files.items():
        (tmp_path / "p").mkdir(exist_ok=True)
        (tmp_path / "p" / name).write_text(text)
    assert import_cycles(import_graph(tmp_path, "p")) == expected


def test_imports_are_read_everywhere_in_a_file(tmp_path):
    path = tmp_path / "a.py"
    path.write_text("import os.path\ndef f():\n    from tools.reproduce import main, cells\n")
    assert imports(path, "p.a") == [("os.path", ()), ("tools.reproduce", ("main", "cells"))]
