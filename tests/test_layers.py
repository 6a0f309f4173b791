"""The layers point one way (docs/ARCHITECTURE.md, "Layers").

Every import of every project module is read from its source, function-level imports
and ``TYPE_CHECKING`` blocks included: an import that climbs back up inside a function
is still a cycle. Then the master is imported, and run, in a fresh interpreter in which
Exudyn and SciPy cannot be imported at all.
"""

from __future__ import annotations

import ast
import subprocess
import sys
import textwrap
from collections.abc import Iterable, Mapping
from pathlib import Path
from typing import NamedTuple

import pytest

from cosim.graph import strongly_connected

ROOT = Path(__file__).resolve().parents[1]

#: package -> the project packages it may import (itself always)
ALLOWED = {
    "plant_exudyn": set(),
    "controllers": set(),
    "fmus": {"plant_exudyn", "controllers"},
    "cosim": set(),
    "atvsim": {"cosim", "fmus", "plant_exudyn", "controllers"},
}
#: third-party libraries a layer must not import (the master runs without them)
FORBIDDEN = {"cosim": {"exudyn", "scipy", "matplotlib", "dask", "control"}}


def _module_name(path: Path, root: Path = ROOT) -> str:
    parts = list(path.relative_to(root).with_suffix("").parts)
    if parts[-1] == "__init__":
        parts.pop()
    return ".".join(parts)


def _is_module(name: str, root: Path) -> bool:
    """Whether ``name`` is a module or package of the tree under ``root``."""
    path = root.joinpath(*name.split("."))
    return path.with_suffix(".py").is_file() or (path / "__init__.py").is_file()


def _imports(path: Path, root: Path = ROOT) -> set[str]:
    """Every module imported anywhere in ``path`` (absolute names, relative ones resolved).

    ``from package import module`` is an import of ``package.module``, and of
    ``package`` itself only when some imported name is not a module of it."""
    name = _module_name(path, root)
    package = name.split(".") if path.name == "__init__.py" else name.split(".")[:-1]
    out: set[str] = set()
    for node in ast.walk(ast.parse(path.read_text(encoding="utf-8"), str(path))):
        if isinstance(node, ast.Import):
            out.update(a.name for a in node.names)
        elif isinstance(node, ast.ImportFrom):
            if node.level:
                base = package[: len(package) - node.level + 1]
                module = ".".join([*base, *([node.module] if node.module else [])])
            else:
                module = node.module
            submodules = {f"{module}.{a.name}" for a in node.names if _is_module(f"{module}.{a.name}", root)}
            out.update(submodules)
            if len(submodules) < len(node.names):
                out.add(module)
    return out


def _graph(tops: Iterable[str] = ALLOWED, root: Path = ROOT) -> dict[str, set[str]]:
    graph = {}
    for top in tops:
        for path in sorted((root / top).rglob("*.py")):
            graph[_module_name(path, root)] = _imports(path, root)
    return graph


class Cycle(NamedTuple):
    """One import circle: a shortest ``path`` of imports round it, and all the
    ``modules`` of its strongly connected component."""

    path: list[str]
    modules: list[str]

    def __str__(self) -> str:
        others = sorted(set(self.modules) - set(self.path))
        return " -> ".join(self.path) + (f" (on circles with it too: {', '.join(others)})" if others else "")


def import_cycles(graph: Mapping[str, set[str]], packages: Iterable[str]) -> list[Cycle]:
    """Every import circle among the modules of ``packages``: one per strongly connected
    component of the import graph that holds more than one module, or one module that
    imports itself. Imports of modules outside ``packages`` are left out."""
    tops = set(packages)
    nodes = sorted(m for m in graph if m.split(".")[0] in tops)
    edges = {m: sorted(i for i in graph[m] if i in graph and i.split(".")[0] in tops) for m in nodes}
    cycles = []
    for component in strongly_connected(nodes, edges):
        first = min(component)
        if len(component) > 1 or first in edges[first]:
            cycles.append(Cycle(_cycle_through(first, set(component), edges), sorted(component)))
    return sorted(cycles)


def _cycle_through(start: str, component: set[str], edges: Mapping[str, list[str]]) -> list[str]:
    """A shortest path of imports from ``start`` back to itself inside ``component``."""
    parent: dict[str, str] = {}
    frontier = [start]
    while frontier:
        following = []
        for module in frontier:
            for nxt in edges[module]:
                if nxt == start:
                    back = [module]
                    while back[-1] != start:
                        back.append(parent[back[-1]])
                    return [*reversed(back), start]
                if nxt in component and nxt not in parent:
                    parent[nxt] = module
                    following.append(nxt)
        frontier = following
    raise AssertionError(f"{start} is on no cycle of {sorted(component)}")


def test_every_import_points_down_the_layers():
    wrong = []
    for module, imports in _graph().items():
        layer = module.split(".")[0]
        for imported in sorted(imports):
            top = imported.split(".")[0]
            if top in ALLOWED and top != layer and top not in ALLOWED[layer]:
                wrong.append(f"{module} imports {imported} ({layer} may import {sorted(ALLOWED[layer])})")
            if top in FORBIDDEN.get(layer, ()):
                wrong.append(f"{module} imports {imported}: the master must run without {top}")
    assert not wrong, "\n".join(wrong)


def test_the_graph_reader_sees_function_level_and_relative_imports(tmp_path):
    # The test above is only as good as its reader: it must see an import hidden in a function.
    graph = _graph()
    assert "cosim.errors" in graph["cosim.execution"]  # `from .errors import ...`
    assert "fmpy.sundials" in graph["cosim.me"]  # imported inside a method
    assert {"cosim.ssp", "atvsim.scenario"} <= graph["atvsim.cli"]


#: the packages that must hold no import cycle, TYPE_CHECKING and function-level imports counted
ACYCLIC = ("cosim", "plant_exudyn")


def test_no_import_cycle_in_the_master_or_the_plant():
    cycles = import_cycles(_graph(), ACYCLIC)
    assert not cycles, "import cycles:\n" + "\n".join(map(str, cycles))


def test_the_cycle_finder_sees_a_cycle():
    graph = {
        "p.a": {"p.b", "numpy"},
        "p.b": {"p.c"},
        "p.c": {"p.a", "q.x"},
        "p.d": {"p.a"},
        "q.x": {"q.x"},
        "q.y": {"p.a"},
        "r.z": {"r.z"},  # not a package looked at
    }
    cycles = import_cycles(graph, ["p", "q"])
    assert [c.path for c in cycles] == [["p.a", "p.b", "p.c", "p.a"], ["q.x", "q.x"]]
    assert import_cycles({"p.a": {"p.b"}, "p.b": set()}, ["p"]) == []
    # a component of several circles is named whole
    (both,) = import_cycles({"p.a": {"p.b", "p.c"}, "p.b": {"p.a"}, "p.c": {"p.a"}}, ["p"])
    assert str(both) == "p.a -> p.b -> p.a (on circles with it too: p.c)"


def test_the_cycle_finder_reads_type_checking_and_function_level_imports(tmp_path):
    package = tmp_path / "pkg"
    package.mkdir()
    (package / "__init__.py").write_text("")
    (package / "a.py").write_text(
        "from typing import TYPE_CHECKING\nif TYPE_CHECKING:\n    from .b import B\n"
    )
    (package / "b.py").write_text("class B:\n    def f(self):\n        from . import a\n")
    (package / "c.py").write_text("from . import a\n")
    graph = _graph(["pkg"], tmp_path)
    assert graph["pkg.c"] == {"pkg.a"}  # a module imported from its package, not the package
    assert [c.path for c in import_cycles(graph, ["pkg"])] == [["pkg.a", "pkg.b", "pkg.a"]]


MASTER_ALONE = textwrap.dedent(
    """
    import importlib.abc, sys

    class Refuse(importlib.abc.MetaPathFinder):
        def find_spec(self, name, path=None, target=None):
            if name.split(".")[0] in ("exudyn", "scipy", "fmus", "controllers", "plant_exudyn", "atvsim"):
                raise ImportError(f"{name} is not available to the master")
            return None

    sys.meta_path.insert(0, Refuse())
    import cosim, cosim.execution, cosim.me, cosim.ssp, cosim.validation, cosim.kernel
    result = cosim.simulate(sys.argv[1], outdir=None)
    print(result.status.value, f"{result['integrator.y'][-1]:.6f}")
    """
)


@pytest.fixture
def decay_system(fmus, tmp_path) -> Path:
    path = tmp_path / "decay.toml"
    path.write_text(
        textwrap.dedent(
            f"""
            [simulation]
            step = 0.01
            stop = 1.0
            [components.integrator]
            fmu = {str(fmus["integrator"])!r}
            parameters = {{ x0 = 1.0 }}
            [components.gain]
            fmu = {str(fmus["gain"])!r}
            parameters = {{ k = -1.0 }}
            [[connections]]
            from = "integrator.y"
            to = "gain.u"
            gain = 1.0
            [[connections]]
            from = "gain.y"
            to = "integrator.u"
            """
        )
    )
    return path


def test_the_master_imports_and_runs_without_exudyn_scipy_or_the_application(decay_system):
    proc = subprocess.run(
        [sys.executable, "-c", MASTER_ALONE, str(decay_system)],
        capture_output=True,
        text=True,
        cwd=ROOT,
        timeout=120,
    )
    assert proc.returncode == 0, proc.stderr
    status, y = proc.stdout.split()
    assert status == "completed"
    # Jacobi: y[n+1] = y[n] + h*g[n], g[n+1] = -y[n], from y = 1, g = -1 (the initial propagation)
    expected, g, h = 1.0, -1.0, 0.01
    for _ in range(100):
        expected, g = expected + h * g, -expected
    assert float(y) == pytest.approx(expected, abs=1e-6)  # printed to 6 decimals


@pytest.mark.exudyn
def test_building_a_closed_loop_scenario_loads_no_exudyn_into_the_master():
    """With the FMUs built (building the plant FMU imports it, once per source change), the
    master process only finds files and start values for the standard systems: the
    plant's Exudyn runs inside the plant FMU, and the learnt-parameter paths live with
    the WSM FMU, not with the offline learning tool."""
    from fmus.catalog import standard_fmu

    for name in ("plant", "wsm", "controller"):
        standard_fmu(name)  # into this session's cache, which the child inherits
    code = textwrap.dedent(
        """
        import sys
        from atvsim.scenario import load_scenario, scenario_system
        spec = scenario_system(load_scenario("scenarios/control/fig06_closed_loop.toml"))
        assert [c.name for c in spec.components] == ["plant", "sensors", "estimator", "wsm", "controller"]
        heavy = ("exudyn", "scipy", "plant_exudyn.model", "matplotlib")
        print(" ".join(m for m in heavy if m in sys.modules))
        """
    )
    proc = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, cwd=ROOT, timeout=300)
    assert proc.returncode == 0, proc.stderr
    assert proc.stdout.strip() == "", f"loaded: {proc.stdout}"
