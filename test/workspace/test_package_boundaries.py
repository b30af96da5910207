"""Package boundaries: what each package imports is what its package.xml declares, no cycles.

The imports are read from the source (``ast``), the dependencies from each ``package.xml``;
every top-level module a package imports must map to one of its ``<exec_depend>`` keys (the
project's packages by name, ROS packages by name, Python packages by their rosdep key).

Inside the packages: no two modules import each other, directly or round a circle (the
imports a module runs when it is loaded, ``if TYPE_CHECKING:`` blocks included); no import
is put off into a function to hide one (:data:`LATE_IMPORTS` lists the few that wait for a
reason); and cipm_core's wings are layered, robot <- gait <- wholebody (:data:`WINGS`).
"""

from __future__ import annotations

import ast
import subprocess
import sys
import xml.etree.ElementTree as ET
from functools import cache
from pathlib import Path

import pytest

REPO = Path(__file__).resolve().parents[2]
SRC = REPO / "src"
PACKAGES = tuple(sorted(p.parent.name for p in SRC.glob("*/package.xml")))
PURE_LIBRARY = "cipm_core"

# Python distribution imported -> rosdep key declared in package.xml.
ROSDEP_KEYS = {
    "numpy": "python3-numpy",
    "scipy": "python3-scipy",
    "matplotlib": "python3-matplotlib",
    "yaml": "python3-yaml",
    "pybullet": "python3-pybullet-pip",
    "mujoco": "python3-mujoco-pip",
    "rosbags": "python3-rosbags-pip",
    "dask": "python3-dask-distributed-pip",
}
# ROS 2 packages a module may import under their own name.
ROS_PACKAGES = {
    "rclpy", "rcl_interfaces", "builtin_interfaces", "std_msgs", "std_srvs", "sensor_msgs",
    "geometry_msgs", "nav_msgs", "trajectory_msgs", "visualization_msgs", "rosgraph_msgs",
    "diagnostic_msgs", "tf2_msgs", "launch", "launch_ros", "ament_index_python",
}


# cipm_core's wings, lowest first: a module of one imports no module of a wing after it.
WINGS = ("robot", "gait", "wholebody")

# (source file under src/, module) of the imports that are made in a function on purpose.
LATE_IMPORTS = {
    # About 1 s to import, and only a run on a Dask cluster needs it (the default executor
    # runs the walks in this process).
    ("cipm_tools/cipm_tools/distributed.py", "dask.distributed"),
    # About 0.3 s to import MuJoCo, and only a run with engine "mujoco" needs it (PyBullet is
    # the default engine).
    ("cipm_sim_bridge/cipm_sim_bridge/engines.py", "cipm_sim_bridge.mujoco_backend"),
}


# Project packages used by name, not imported: executables started (launch file, runner) and
# the share directory of the URDF.
USED_BY_NAME = {
    "cipm_bringup": {"cipm_core", "cipm_planner", "cipm_sim_bridge"},
    "cipm_tools": {"cipm_planner"},
}


def sources(package: str) -> list[Path]:
    """Python files of a package: its modules and launch files (setup.py excluded)."""
    root = SRC / package
    return sorted(p for p in root.rglob("*.py") if p.name != "setup.py")


@cache
def imported_modules(package: str) -> frozenset[str]:
    """Top-level names of every module the package's sources import (relative ones excluded)."""
    found: set[str] = set()
    for path in sources(package):
        tree = ast.parse(path.read_text(encoding="utf-8"), filename=str(path))
        for node in ast.walk(tree):
            if isinstance(node, ast.Import):
                found.update(alias.name.split(".")[0] for alias in node.names)
            elif isinstance(node, ast.ImportFrom) and node.level == 0 and node.module:
                found.add(node.module.split(".")[0])
    return frozenset(found - set(sys.stdlib_module_names) - {"__future__"})


@cache
def declared(package: str) -> frozenset[str]:
    """The package's run-time dependencies (``depend`` and ``exec_depend``)."""
    root = ET.parse(SRC / package / "package.xml").getroot()
    return frozenset(
        (element.text or "").strip()
        for tag in ("depend", "exec_depend")
        for element in root.iter(tag)
    )


def dependency_key(module: str) -> str:
    """The package.xml key that provides a top-level module."""
    if module in PACKAGES or module in ROS_PACKAGES:
        return module
    if module in ROSDEP_KEYS:
        return ROSDEP_KEYS[module]
    raise AssertionError(f"no package.xml key known for the imported module {module!r}")


def project_dependencies(package: str) -> set[str]:
    """The project's packages that ``package`` imports (itself excluded)."""
    return {m for m in imported_modules(package) if m in PACKAGES and m != package}


def module_name(path: Path) -> str:
    """The dotted name of a package's module (``cipm_core.gait.pattern``) or launch file."""
    package = path.relative_to(SRC).parts[0]
    parts = path.relative_to(SRC / package).with_suffix("").parts
    return ".".join(parts).removesuffix(".__init__")


@cache
def project_modules() -> dict[str, Path]:
    """Every module of every package's Python package, by dotted name."""
    return {
        module_name(path): path
        for package in PACKAGES
        for path in sorted((SRC / package / package).rglob("*.py"))
    }


def _imported_names(node: ast.Import | ast.ImportFrom, module: str) -> set[str]:
    """The modules an import statement loads: ``from a import b`` names ``a.b`` if a module."""
    if isinstance(node, ast.Import):
        return {alias.name for alias in node.names}
    base = node.module or ""
    if node.level:  # relative: resolved against the importing module's package
        package = module.split(".")[: len(module.split(".")) - node.level]
        base = ".".join([*package, *([base] if base else [])])
    modules = project_modules()
    return {
        f"{base}.{alias.name}" if f"{base}.{alias.name}" in modules else base
        for alias in node.names
    }


def _load_time_imports(tree: ast.Module) -> list[ast.Import | ast.ImportFrom]:
    """The imports a module runs when it is loaded: outside every function and lambda."""
    found: list[ast.Import | ast.ImportFrom] = []

    def visit(node: ast.AST) -> None:
        for child in ast.iter_child_nodes(node):
            if isinstance(child, (ast.Import, ast.ImportFrom)):
                found.append(child)
            elif not isinstance(child, (ast.FunctionDef, ast.AsyncFunctionDef, ast.Lambda)):
                visit(child)

    visit(tree)
    return found


def _function_imports(tree: ast.Module) -> list[ast.Import | ast.ImportFrom]:
    """The imports inside a function or lambda, at any depth."""
    load_time = {id(node) for node in _load_time_imports(tree)}
    return [
        node for node in ast.walk(tree)
        if isinstance(node, (ast.Import, ast.ImportFrom)) and id(node) not in load_time
    ]


@cache
def module_graph() -> dict[str, frozenset[str]]:
    """Module -> the project modules it imports when it is loaded."""
    modules = project_modules()
    graph = {}
    for name, path in modules.items():
        tree = ast.parse(path.read_text(encoding="utf-8"), filename=str(path))
        imported: set[str] = set()
        for node in _load_time_imports(tree):
            imported |= _imported_names(node, name)
        graph[name] = frozenset(m for m in imported if m in modules and m != name)
    return graph


def find_cycle(graph: dict[str, frozenset[str]]) -> list[str]:
    """One circle of imports (its modules, the first repeated at the end), or [] if none."""
    done: set[str] = set()
    path: list[str] = []
    on_path: set[str] = set()

    def visit(node: str) -> list[str]:
        path.append(node)
        on_path.add(node)
        for successor in sorted(graph[node]):
            if successor in on_path:
                return [*path[path.index(successor):], successor]
            if successor not in done:
                cycle = visit(successor)
                if cycle:
                    return cycle
        on_path.discard(path.pop())
        done.add(node)
        return []

    for start in sorted(graph):
        if start not in done:
            cycle = visit(start)
            if cycle:
                return cycle
    return []


def test_every_package_is_found() -> None:
    """The six packages of the layout are there (the tests below cover each)."""
    assert PACKAGES == (
        "cipm_bringup", "cipm_core", "cipm_msgs_py", "cipm_planner", "cipm_sim_bridge",
        "cipm_tools",
    )


@pytest.mark.parametrize("package", PACKAGES)
def test_package_xml_declares_every_import(package: str) -> None:
    """Every module a package imports is provided by one of its declared dependencies."""
    missing = {
        module: dependency_key(module)
        for module in imported_modules(package) - {package}
        if dependency_key(module) not in declared(package)
    }
    assert not missing, f"{package}/package.xml lacks {sorted(set(missing.values()))}"


@pytest.mark.parametrize("package", PACKAGES)
def test_package_xml_declares_no_unused_project_package(package: str) -> None:
    """A project package declared as a dependency is imported (so the graph below is true)."""
    declared_project = {d for d in declared(package) if d in PACKAGES}
    assert declared_project - USED_BY_NAME.get(package, set()) <= project_dependencies(package)


def test_no_import_cycle_between_packages() -> None:
    """The packages' imports form a directed acyclic graph."""
    graph = {package: project_dependencies(package) for package in PACKAGES}
    order: list[str] = []
    visiting: set[str] = set()

    def visit(package: str, path: tuple[str, ...]) -> None:
        if package in order:
            return
        assert package not in visiting, f"import cycle: {' -> '.join((*path, package))}"
        visiting.add(package)
        for dependency in sorted(graph[package]):
            visit(dependency, (*path, package))
        visiting.discard(package)
        order.append(package)

    for package in PACKAGES:
        visit(package, ())
    assert not graph[PURE_LIBRARY]


def test_cycle_finder_finds_a_circle() -> None:
    """The finder names the modules of a circle, and finds none in a layered graph."""
    circle = {"a": frozenset({"b"}), "b": frozenset({"c"}), "c": frozenset({"a"}),
              "d": frozenset({"a"})}
    assert find_cycle(circle) == ["a", "b", "c", "a"]
    assert find_cycle({"a": frozenset({"b", "c"}), "b": frozenset({"c"}), "c": frozenset()}) == []


def test_no_import_cycle_between_modules() -> None:
    """No module imports itself round a circle of load-time imports (cipm_core's included)."""
    graph = module_graph()
    assert "cipm_core.gait.pattern" in graph and "cipm_core.wholebody.feasibility" in graph
    cycle = find_cycle(graph)
    assert not cycle, f"import circle: {' -> '.join(cycle)}"


def test_no_import_in_a_function() -> None:
    """Every package's modules and launch files import at load time, bar LATE_IMPORTS."""
    found = set()
    for package in PACKAGES:
        for path in sources(package):
            tree = ast.parse(path.read_text(encoding="utf-8"), filename=str(path))
            for node in _function_imports(tree):
                for module in _imported_names(node, module_name(path)):
                    found.add((str(path.relative_to(SRC)), module, node.lineno))
    late = {(source, module) for source, module, _ in found}
    unexplained = sorted(f for f in found if (f[0], f[1]) not in LATE_IMPORTS)
    assert not unexplained, f"imports in a function (move them to the top): {unexplained}"
    assert late == LATE_IMPORTS, f"LATE_IMPORTS lists what nothing imports: {LATE_IMPORTS - late}"


def _wing(module: str) -> str | None:
    parts = module.split(".")
    return parts[1] if parts[0] == PURE_LIBRARY and len(parts) > 2 and parts[1] in WINGS else None


def test_core_wings_are_layered() -> None:
    """Robot imports no gait or wholebody module, gait no wholebody module.

    And what the wings import from cipm_core's top level (errors, validation, phases, ...)
    imports no wing: it lies below all three.
    """
    graph = module_graph()
    rank = {None: -1, **{wing: k for k, wing in enumerate(WINGS)}}
    upward = sorted(
        (module, imported)
        for module, imports in graph.items() if _wing(module)
        for imported in imports
        if rank[_wing(imported)] > rank[_wing(module)]
    )
    assert not upward, f"a wing imports one above it: {upward}"
    below = {
        imported
        for module, imports in graph.items() if _wing(module)
        for imported in imports
        if imported.startswith(f"{PURE_LIBRARY}.") and _wing(imported) is None
    }
    assert {"cipm_core.errors", "cipm_core.validation", "cipm_core.phases"} <= below
    into_wings = sorted((m, i) for m in below for i in graph[m] if _wing(i))
    assert not into_wings, f"a module below the wings imports one of them: {into_wings}"


def test_contract_package_imports_only_the_pure_library() -> None:
    """cipm_msgs_py is the bottom of the ROS layer: of the project it imports cipm_core only."""
    assert project_dependencies("cipm_msgs_py") == {PURE_LIBRARY}


def test_pure_library_imports_nothing_of_ros() -> None:
    """cipm_core imports no ROS package and no other project package (source scan)."""
    assert imported_modules(PURE_LIBRARY) <= {PURE_LIBRARY, "numpy", "scipy"}
    assert declared(PURE_LIBRARY) == {"python3-numpy", "python3-scipy"}


def _run_fresh(code: str) -> None:
    """Run ``code`` in a fresh interpreter; it must exit 0 (its stderr is the failure)."""
    result = subprocess.run(
        [sys.executable, "-c", code], capture_output=True, text=True, timeout=120
    )
    assert result.returncode == 0, result.stderr


def test_pure_library_loads_without_rclpy() -> None:
    """Importing every cipm_core module leaves rclpy (and every *_msgs package) unloaded."""
    modules = sorted(
        ".".join(p.relative_to(SRC / PURE_LIBRARY).with_suffix("").parts).removesuffix(
            ".__init__"
        )
        for p in sources(PURE_LIBRARY)
    )
    code = (
        "import importlib, sys\n"
        f"for name in {modules!r}: importlib.import_module(name)\n"
        "ros = sorted(m for m in sys.modules if m.split('.')[0] == 'rclpy'"
        " or m.split('.')[0].endswith('_msgs'))\n"
        "print(len(sys.modules)); assert not ros, ros\n"
    )
    _run_fresh(code)


@pytest.mark.parametrize(
    "module", ["cipm_sim_bridge.sim_bridge_node", "cipm_sim_bridge.energy_monitor_node"]
)
def test_nodes_without_a_planner_load_no_pendulum_model(module: str) -> None:
    """The simulator and the energy monitor read walks but plan none: no SciPy integrator."""
    code = (
        f"import sys, {module}\n"
        "loaded = sorted(m for m in sys.modules if m in ('scipy.integrate',"
        " 'cipm_core.gait.cipm', 'cipm_core.gait.ipm', 'cipm_core.gait.pattern'))\n"
        "assert not loaded, loaded\n"
    )
    _run_fresh(code)


@pytest.mark.parametrize(
    "module",
    ["cipm_sim_bridge.backend", "cipm_sim_bridge.pybullet_backend", "cipm_sim_bridge.stabilizer"],
)
def test_simulator_modules_load_without_rclpy(module: str) -> None:
    """The backend and the stabiliser are plain Python modules (no rclpy once imported)."""
    code = f"import sys, {module}; assert 'rclpy' not in sys.modules"
    _run_fresh(code)


def _third_party_imports(packages: tuple[str, ...]) -> list[str]:
    """Every module path outside the project that the packages' modules import absolutely."""
    found: set[str] = set()
    for package in packages:
        for path in sources(package):
            for node in ast.walk(ast.parse(path.read_text(encoding="utf-8"))):
                names = (
                    [a.name for a in node.names] if isinstance(node, ast.Import)
                    else [node.module] if isinstance(node, ast.ImportFrom)
                    and node.module and not node.level else []
                )
                found.update(n for n in names if n.split(".")[0] not in PACKAGES)
    return sorted(found)


# A fork server: the parent loads the third-party modules once, then each project module is
# imported first in a forked child, whose sys.modules holds no project module.
_FIRST_IMPORT = """
import importlib, os, sys
preload, modules = sys.argv[1].split(","), sys.argv[2].split(",")
for name in preload:
    try:
        importlib.import_module(name)
    except ImportError:
        pass  # an optional import the module itself guards
project = set(sys.argv[3].split(","))
loaded = sorted(m for m in sys.modules if m.split(".")[0] in project)
assert not loaded, loaded
bad = []
for module in modules:
    read, write = os.pipe()
    pid = os.fork()
    if pid == 0:
        os.close(read)
        try:
            importlib.import_module(module)
        except BaseException as error:
            os.write(write, f"{type(error).__name__}: {error}".encode())
            os._exit(1)
        os._exit(0)
    os.close(write)
    with os.fdopen(read) as pipe:
        message = pipe.read()
    _, status = os.waitpid(pid, 0)
    if status != 0:
        bad.append((module, message or f"wait status {status}"))
print(bad)
sys.exit(1 if bad else 0)
"""


def test_every_module_imports_first_in_a_fresh_interpreter() -> None:
    """Each library module can be the first project module imported (no circular import).

    The third-party modules the packages import are loaded once before the fork: they
    cannot hide an import order between the project's own modules.
    """
    packages = ("cipm_core", "cipm_msgs_py", "cipm_planner", "cipm_sim_bridge")
    modules = sorted(
        ".".join(path.relative_to(SRC / package).with_suffix("").parts)
        for package in packages
        for path in (SRC / package / package).rglob("*.py")
        if path.name != "__init__.py"
    )
    result = subprocess.run(
        [sys.executable, "-c", _FIRST_IMPORT, ",".join(_third_party_imports(packages)),
         ",".join(modules), ",".join(PACKAGES)],
        capture_output=True, text=True, timeout=600,
    )
    assert result.returncode == 0, result.stdout + result.stderr
