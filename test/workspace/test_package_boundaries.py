"""Package boundaries: what each package imports is what its package.xml declares, no cycles.

The imports are read from the source (``ast``), the dependencies from each ``package.xml``;
every top-level module a package imports must map to one of its ``<exec_depend>`` keys (the
project's packages by name, ROS packages by name, Python packages by their rosdep key).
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
    "rosbags": "python3-rosbags-pip",
    "dask": "python3-dask-distributed-pip",
}
# ROS 2 packages a module may import under their own name.
ROS_PACKAGES = {
    "rclpy", "rcl_interfaces", "builtin_interfaces", "std_msgs", "std_srvs", "sensor_msgs",
    "geometry_msgs", "nav_msgs", "trajectory_msgs", "visualization_msgs", "rosgraph_msgs",
    "diagnostic_msgs", "tf2_msgs", "launch", "launch_ros", "ament_index_python",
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


def test_contract_package_imports_only_the_pure_library() -> None:
    """cipm_msgs_py is the bottom of the ROS layer: of the project it imports cipm_core only."""
    assert project_dependencies("cipm_msgs_py") == {PURE_LIBRARY}


def test_pure_library_imports_nothing_of_ros() -> None:
    """cipm_core imports no ROS package and no other project package (source scan)."""
    assert imported_modules(PURE_LIBRARY) <= {PURE_LIBRARY, "numpy", "scipy"}
    assert declared(PURE_LIBRARY) == {"python3-numpy", "python3-scipy"}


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
    result = subprocess.run(
        [sys.executable, "-c", code], capture_output=True, text=True, timeout=120
    )
    assert result.returncode == 0, result.stderr


@pytest.mark.parametrize(
    "module",
    ["cipm_sim_bridge.backend", "cipm_sim_bridge.pybullet_backend", "cipm_sim_bridge.stabilizer"],
)
def test_simulator_modules_load_without_rclpy(module: str) -> None:
    """The backend and the stabiliser are plain Python modules (no rclpy once imported)."""
    code = f"import sys, {module}; assert 'rclpy' not in sys.modules"
    result = subprocess.run(
        [sys.executable, "-c", code], capture_output=True, text=True, timeout=120
    )
    assert result.returncode == 0, result.stderr


def test_every_module_imports_first_in_a_fresh_interpreter() -> None:
    """Each library module can be the first one imported (no circular import by entry point)."""
    import subprocess
    import sys

    modules = sorted(
        ".".join(path.relative_to(SRC / package).with_suffix("").parts)
        for package in ("cipm_core", "cipm_msgs_py", "cipm_planner", "cipm_sim_bridge")
        for path in (SRC / package / package).rglob("*.py")
        if path.name != "__init__.py"
    )
    script = (
        "import importlib, subprocess, sys\n"
        "bad = []\n"
        "for m in sys.argv[1:]:\n"
        "    r = subprocess.run([sys.executable, '-c', f'import {m}'], capture_output=True,"
        " text=True)\n"
        "    if r.returncode: bad.append((m, r.stderr.strip().splitlines()[-1]))\n"
        "print(bad)\n"
        "sys.exit(1 if bad else 0)\n"
    )
    result = subprocess.run(
        [sys.executable, "-c", script, *modules], capture_output=True, text=True, timeout=600
    )
    assert result.returncode == 0, result.stdout + result.stderr
