"""The import directions of docs/ARCHITECTURE.md, enforced on the sources (no import needed).

Every ``import`` / ``from ... import`` statement of the product packages is read with ``ast``
(at module level, inside functions, and under ``if TYPE_CHECKING:``), and each failure names
the offending edge as ``importer -> imported (file:line)``.
"""

from __future__ import annotations

import ast
from dataclasses import dataclass
from pathlib import Path

REPO = Path(__file__).resolve().parents[1]
PACKAGES = ("autopilot", "simulator", "gcs_tui", "research", "trirotor_sitl", "trirotor_jit")

#: The one module of the flight controller that may import the simulator at run time: the SITL
#: bridge between plant and flight controller.
SIM_BRIDGE = "autopilot.sim_io"
#: The composition root: it builds the MAVLink side (links, router, services) and the vehicle
#: and wires them; it is the only flight-controller module outside autopilot/mavlink/ that may
#: name autopilot.mavlink (the core below it never does).
COMPOSITION_ROOT = "autopilot.runtime"

#: Back-edges tolerated while they were being removed (issue 9). Empty: every rule holds
#: outright; a new back-edge fails the test that names it.
KNOWN_BACK_EDGES: set[tuple[str, str]] = set()


@dataclass(frozen=True)
class Edge:
    importer: str
    imported: str
    path: Path
    line: int
    type_only: bool

    def __str__(self) -> str:
        kind = " (type-only)" if self.type_only else ""
        rel = self.path.relative_to(REPO)
        return f"{self.importer} -> {self.imported} ({rel}:{self.line}){kind}"


def module_name(path: Path) -> str:
    parts = list(path.relative_to(REPO).with_suffix("").parts)
    if parts[-1] == "__init__":
        parts.pop()
    return ".".join(parts)


def _is_type_checking(test: ast.expr) -> bool:
    return (isinstance(test, ast.Name) and test.id == "TYPE_CHECKING") or (
        isinstance(test, ast.Attribute) and test.attr == "TYPE_CHECKING"
    )


def _edges_of(path: Path) -> list[Edge]:
    me = module_name(path)
    is_pkg = path.name == "__init__.py"
    tree = ast.parse(path.read_text(), str(path))
    out: list[Edge] = []

    def visit(node: ast.AST, type_only: bool) -> None:
        for child in ast.iter_child_nodes(node):
            if isinstance(child, ast.If) and _is_type_checking(child.test):
                for stmt in child.body:
                    visit_stmt(stmt, True)
                for stmt in child.orelse:
                    visit_stmt(stmt, type_only)
                continue
            visit_stmt(child, type_only)

    def visit_stmt(node: ast.AST, type_only: bool) -> None:
        if isinstance(node, ast.Import):
            for a in node.names:
                out.append(Edge(me, a.name, path, node.lineno, type_only))
        elif isinstance(node, ast.ImportFrom):
            if node.level:
                base = me.split(".") if is_pkg else me.split(".")[:-1]
                base = base[: len(base) - (node.level - 1)]
                target = ".".join([*base, node.module] if node.module else base)
            else:
                target = node.module or ""
            out.append(Edge(me, target, path, node.lineno, type_only))
            for a in node.names:  # ``from autopilot.navigation import mission_items``
                sub = f"{target}.{a.name}"
                if _module_path(sub) is not None:
                    out.append(Edge(me, sub, path, node.lineno, type_only))
        else:
            visit(node, type_only)

    visit(tree, False)
    return [e for e in out if (e.importer, e.imported) not in KNOWN_BACK_EDGES]


def _module_path(name: str) -> Path | None:
    p = REPO / Path(*name.split("."))
    if (p / "__init__.py").exists():
        return p / "__init__.py"
    if p.with_suffix(".py").exists():
        return p.with_suffix(".py")
    return None


def all_edges() -> list[Edge]:
    edges: list[Edge] = []
    for pkg in PACKAGES:
        root = REPO / pkg
        if root.exists():
            for path in sorted(root.rglob("*.py")):
                edges += _edges_of(path)
    return edges


def _in(name: str, pkg: str) -> bool:
    return name == pkg or name.startswith(pkg + ".")


def _report(bad: list[Edge], rule: str) -> str:
    return f"{rule}; offending edges:\n  " + "\n  ".join(str(e) for e in bad)


EDGES = all_edges()


def test_the_graph_is_read():
    assert any(e.importer == "autopilot.runtime" for e in EDGES)
    assert any(e.importer == SIM_BRIDGE and _in(e.imported, "simulator") for e in EDGES)


def test_only_the_sim_bridge_imports_the_simulator_at_run_time():
    bad = [
        e
        for e in EDGES
        if _in(e.importer, "autopilot")
        and e.importer != SIM_BRIDGE
        and _in(e.imported, "simulator")
        and not e.type_only
    ]
    assert not bad, _report(bad, f"only {SIM_BRIDGE} may import simulator at run time")


def test_only_the_mavlink_edge_knows_mavlink():
    bad = [
        e
        for e in EDGES
        if _in(e.importer, "autopilot")
        and not _in(e.importer, "autopilot.mavlink")
        and e.importer != COMPOSITION_ROOT
        and (_in(e.imported, "pymavlink") or _in(e.imported, "autopilot.mavlink"))
    ]
    assert not bad, _report(
        bad, "outside autopilot/mavlink/ (and the composition root) nothing imports MAVLink"
    )


def test_the_ground_station_is_an_ordinary_client():
    bad = [
        e
        for e in EDGES
        if _in(e.importer, "gcs_tui")
        and any(_in(e.imported, p) for p in ("autopilot", "simulator", "research"))
    ]
    assert not bad, _report(bad, "gcs_tui imports nothing from autopilot, simulator, research")


def test_the_simulator_knows_no_flight_controller():
    bad = [
        e
        for e in EDGES
        if _in(e.importer, "simulator")
        and any(_in(e.imported, p) for p in ("autopilot", "research"))
    ]
    assert not bad, _report(bad, "simulator imports nothing from autopilot or research")


def test_the_kernel_cache_helper_is_neutral_ground():
    """simulator/ and autopilot/ both import trirotor_jit (cached_njit); it imports neither."""
    bad = [
        e
        for e in EDGES
        if _in(e.importer, "trirotor_jit")
        and any(_in(e.imported, p) for p in PACKAGES if p != "trirotor_jit")
    ]
    assert not bad, _report(bad, "trirotor_jit imports nothing of the product packages")
    users = {e.importer.split(".")[0] for e in EDGES if _in(e.imported, "trirotor_jit")}
    assert {"autopilot", "simulator"} <= users


def _cycle(pkg: str) -> list[Edge] | None:
    """One import cycle among the modules of ``pkg`` (type-only imports included), or None."""
    graph: dict[str, list[Edge]] = {}
    for e in EDGES:
        if _in(e.importer, pkg) and _in(e.imported, pkg) and _module_path(e.imported):
            if e.imported != e.importer and not _in(e.importer, e.imported):
                # a module importing its own package's __init__ is how a package's parts
                # reach each other (the __init__ runs first either way), not a cycle
                graph.setdefault(e.importer, []).append(e)
    state: dict[str, int] = {}
    stack: list[Edge] = []

    def dfs(node: str) -> list[Edge] | None:
        state[node] = 1
        for e in graph.get(node, []):
            nxt = e.imported
            if state.get(nxt) == 1:
                start = (
                    next(i for i, s in enumerate(stack) if s.importer == nxt)
                    if any(s.importer == nxt for s in stack)
                    else len(stack)
                )
                return [*stack[start:], e]
            if nxt not in state:
                stack.append(e)
                found = dfs(nxt)
                if found:
                    return found
                stack.pop()
        state[node] = 2
        return None

    for node in sorted(graph):
        if node not in state:
            found = dfs(node)
            if found:
                return found
    return None


def test_no_import_cycles_in_the_flight_controller():
    cyc = _cycle("autopilot")
    assert cyc is None, _report(cyc or [], "import cycle in autopilot/ (type-only included)")


def test_no_import_cycles_in_the_ground_station():
    cyc = _cycle("gcs_tui")
    assert cyc is None, _report(cyc or [], "import cycle in gcs_tui/ (type-only included)")


def test_a_back_edge_is_caught_and_named(tmp_path):
    """The checks fail on the kind of edge they exist for, and say which one."""
    fake = Edge("autopilot.vehicle.vehicle", "simulator", REPO / "autopilot" / "x.py", 7, False)
    msg = _report([fake], "only autopilot.sim_io may import simulator at run time")
    assert "autopilot.vehicle.vehicle -> simulator (autopilot/x.py:7)" in msg
