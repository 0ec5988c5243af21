"""No import cycle between the modules of `siamgrasp`, counting every import statement
wherever it stands: at the top, inside a function, or under `if TYPE_CHECKING:`.

A function-level import breaks a cycle at run time only; the two modules still need each
other, so it counts here as any other import does.
"""

import ast
from collections.abc import Iterable, Mapping
from pathlib import Path

import siamgrasp

PACKAGE = Path(siamgrasp.__file__).parent


def module_name(path: Path, root: Path) -> str:
    """`siamgrasp.sim.config` for root/siamgrasp/sim/config.py, the package for __init__.py."""
    parts = list(path.relative_to(root).with_suffix("").parts)
    return ".".join(parts[:-1] if parts[-1] == "__init__" else parts)


def imported_modules(tree: ast.AST, name: str, is_package: bool, known: set[str]) -> set[str]:
    """The modules in `known` that module `name` imports anywhere in its source `tree`.

    `from P import x` names the module P.x when there is one, else P (x is P's attribute).
    A module's full name passed to a call (`importlib.import_module("siamgrasp.sim")`, or a
    helper that imports it later) counts too. A package's parents are not counted: importing
    a.b.c runs a and a.b first, but Python completes a package that is importing its own
    submodule, so that is no cycle.
    """
    found = set()
    here = name if is_package else name.rpartition(".")[0]
    for node in ast.walk(tree):
        if isinstance(node, ast.Call):
            found |= {arg.value for arg in node.args if isinstance(arg, ast.Constant)} & known
        elif isinstance(node, ast.Import):
            found |= {alias.name for alias in node.names}
        elif isinstance(node, ast.ImportFrom):
            base = node.module or ""
            if node.level:  # relative: from the package `level - 1` floors up
                anchor = here.split(".")[: len(here.split(".")) - (node.level - 1)]
                base = ".".join(anchor + ([base] if base else []))
            for alias in node.names:
                child = f"{base}.{alias.name}"
                found.add(child if child in known else base)
    return {module for module in found if module in known and module != name}


def import_graph(root: Path = PACKAGE.parent, package: str = "siamgrasp") -> dict[str, set[str]]:
    """Every module of `package` (below `root`) and the modules of `package` it imports."""
    paths = {module_name(path, root): path for path in sorted((root / package).rglob("*.py"))}
    known = set(paths)
    return {
        name: imported_modules(
            ast.parse(path.read_text(), str(path)), name, path.name == "__init__.py", known
        )
        for name, path in paths.items()
    }


def cycles(graph: Mapping[str, Iterable[str]]) -> list[list[str]]:
    """The strongly connected components of `graph` with more than one module (each a cycle
    or several sharing modules), sorted; Tarjan's algorithm, iterative."""
    index: dict[str, int] = {}
    low: dict[str, int] = {}
    stack: list[str] = []
    on_stack: set[str] = set()
    found = []
    for start in sorted(graph):
        if start in index:
            continue
        work = [(start, iter(sorted(graph.get(start, ()))))]
        index[start] = low[start] = len(index)
        stack.append(start)
        on_stack.add(start)
        while work:
            node, children = work[-1]
            child = next(children, None)
            if child is not None:
                if child not in index:
                    index[child] = low[child] = len(index)
                    stack.append(child)
                    on_stack.add(child)
                    work.append((child, iter(sorted(graph.get(child, ())))))
                elif child in on_stack:
                    low[node] = min(low[node], index[child])
                continue
            work.pop()
            if work:
                parent = work[-1][0]
                low[parent] = min(low[parent], low[node])
            if low[node] == index[node]:
                component = []
                while True:
                    member = stack.pop()
                    on_stack.discard(member)
                    component.append(member)
                    if member == node:
                        break
                if len(component) > 1:
                    found.append(sorted(component))
    return sorted(found)


def test_the_cycle_finder_finds_a_planted_cycle_and_only_it():
    graph = {"a": {"b"}, "b": {"c"}, "c": {"a", "d"}, "d": {"e"}, "e": set(), "f": {"e"}}
    assert cycles(graph) == [["a", "b", "c"]]
    assert cycles({"a": {"b"}, "b": {"a"}, "c": {"d"}, "d": {"c"}}) == [["a", "b"], ["c", "d"]]
    assert cycles({"a": {"b"}, "b": {"c"}, "c": set()}) == []


def test_a_function_level_import_is_an_edge(tmp_path: Path):
    package = tmp_path / "pkg"
    (package / "sub").mkdir(parents=True)
    (package / "__init__.py").write_text("")
    (package / "sub" / "__init__.py").write_text("from pkg.sub import two\n")
    (package / "one.py").write_text("from pkg.sub import two\n")
    (package / "sub" / "two.py").write_text("def late():\n    from .. import one\n")
    (package / "three.py").write_text("import importlib\nimportlib.import_module('pkg.one')\n")
    graph = import_graph(tmp_path, "pkg")
    assert graph["pkg.one"] == {"pkg.sub.two"} and graph["pkg.sub.two"] == {"pkg.one"}
    assert graph["pkg.three"] == {"pkg.one"} and graph["pkg.sub"] == {"pkg.sub.two"}
    assert cycles(graph) == [["pkg.one", "pkg.sub.two"]]


def test_siamgrasp_has_no_import_cycle():
    graph = import_graph()
    assert len(graph) > 50 and "siamgrasp.sim.config" in graph
    assert cycles(graph) == []


def reachable(graph: Mapping[str, Iterable[str]], starts: Iterable[str]) -> set[str]:
    """Every module the `starts` import, directly or through others."""
    seen, todo = set(), list(starts)
    while todo:
        module = todo.pop()
        if module not in seen:
            seen.add(module)
            todo.extend(graph.get(module, ()))
    return seen


def test_the_robot_interface_needs_no_simulator():
    """A real arm implements `siamgrasp.robot` without MuJoCo: nothing there reaches `sim`."""
    graph = import_graph()
    robot = [module for module in graph if module.startswith("siamgrasp.robot")]
    assert "siamgrasp.robot.interface" in robot
    assert reachable({"a": {"b"}, "b": {"c"}, "d": {"a"}}, ["a"]) == {"a", "b", "c"}
    assert sorted(m for m in reachable(graph, robot) if m.startswith("siamgrasp.sim")) == []
