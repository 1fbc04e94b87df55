"""The house's shape, kept by a test: layers import only downward, no import loops, small rooms.

core <- control <- identification, planning <- config <- node_logic, cli, study <- ros. Read from the
AST of every module (imports inside functions count too: a late import is still an edge).
"""

import ast
from pathlib import Path

import pytest

PKG = Path(__file__).resolve().parent.parent / "underact2r_ros"
# A subpackage may import its own modules and those of a lower rank; never one of the same rank or higher.
# compiled (which modules run as C extensions) looks the layers up by name, at run time, to report on them.
RANK = {"errors": 0, "compiled": 0, "version": 1, "core": 1, "control": 2, "identification": 3, "planning": 3,
        "config": 4, "node_logic": 5, "cli": 5, "study": 5, "ros": 6}
MAX_MODULE_LINES = 400
MAX_CLASS_LINES = 250


def modules() -> dict[str, Path]:
    out = {}
    for path in sorted(PKG.rglob("*.py")):
        rel = path.relative_to(PKG.parent).with_suffix("")
        name = ".".join(rel.parts)
        out[name.removesuffix(".__init__")] = path
    return out


def imports_of(name: str, path: Path) -> set[str]:
    """Every underact2r_ros module this module imports (a package import names the package)."""
    tree = ast.parse(path.read_text())
    pkg = name if path.name == "__init__.py" else name.rpartition(".")[0]
    out = set()
    for node in ast.walk(tree):
        if isinstance(node, ast.Import):
            out |= {a.name for a in node.names if a.name.startswith("underact2r_ros")}
        elif isinstance(node, ast.ImportFrom):
            if node.level:
                base = pkg.split(".")[: len(pkg.split(".")) - node.level + 1]
                mod = ".".join(base + ([node.module] if node.module else []))
            else:
                mod = node.module or ""
            if not mod.startswith("underact2r_ros"):
                continue
            known = modules()
            subs = [f"{mod}.{a.name}" for a in node.names if f"{mod}.{a.name}" in known]
            out |= set(subs) if subs else {mod}
    return out


def layer(module: str) -> str | None:
    parts = module.split(".")
    return parts[1] if len(parts) > 1 else None


GRAPH = {m: imports_of(m, p) for m, p in modules().items()}


@pytest.mark.parametrize("module", sorted(m for m in GRAPH if layer(m)))
def test_no_import_reaches_up_or_across(module):
    mine = layer(module)
    bad = []
    for target in GRAPH[module]:
        theirs = layer(target)
        if theirs is None:  # the package's face: importing it would pull every layer in
            bad.append(f"{target} (the package face)")
        elif theirs != mine and RANK[theirs] >= RANK[mine]:
            bad.append(target)
    assert not bad, f"{module} ({mine}, rank {RANK[mine]}) imports {bad}"


def test_every_subpackage_has_a_rank():
    assert {layer(m) for m in GRAPH if layer(m)} == set(RANK)


def test_no_import_loops():
    state: dict[str, int] = {}
    stack: list[str] = []

    def visit(m):
        state[m] = 1
        stack.append(m)
        for t in GRAPH.get(m, ()):
            if t not in GRAPH or t == "underact2r_ros":
                continue
            if state.get(t) == 1:
                raise AssertionError("import loop: " + " -> ".join(stack[stack.index(t):] + [t]))
            if t not in state:
                visit(t)
        stack.pop()
        state[m] = 2

    for m in sorted(GRAPH):
        if m not in state:
            visit(m)


def test_rooms_are_small():
    big = []
    for name, path in modules().items():
        text = path.read_text()
        if text.count("\n") > MAX_MODULE_LINES:
            big.append(f"{name}: {text.count(chr(10))} lines")
        for node in ast.walk(ast.parse(text)):
            if isinstance(node, ast.ClassDef) and node.end_lineno - node.lineno + 1 > MAX_CLASS_LINES:
                big.append(f"{name}.{node.name}: {node.end_lineno - node.lineno + 1} lines")
    assert not big, big


def test_rclpy_and_messages_only_in_the_ros_layer():
    ros = ("rclpy", "sensor_msgs", "std_msgs", "nav_msgs", "std_srvs", "geometry_msgs", "diagnostic_msgs",
           "visualization_msgs", "rcl_interfaces", "builtin_interfaces", "rosgraph_msgs")
    bad = []
    for name, path in modules().items():
        if layer(name) == "ros":
            continue
        for node in ast.walk(ast.parse(path.read_text())):
            mods = [a.name for a in node.names] if isinstance(node, ast.Import) else (
                [node.module or ""] if isinstance(node, ast.ImportFrom) else [])
            bad += [f"{name}: {m}" for m in mods if m.split(".")[0] in ros]
    assert not bad, bad
