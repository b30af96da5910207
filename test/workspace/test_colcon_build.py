"""`colcon build` of the repository installs every ament_python package correctly."""

from __future__ import annotations

import os
import re
import subprocess
import sys
from pathlib import Path

import pytest

REPO = Path(__file__).resolve().parents[2]
PACKAGES = (
    "cipm_core", "cipm_msgs_py", "cipm_planner", "cipm_sim_bridge", "cipm_tools", "cipm_bringup"
)
PYTHON_PACKAGES = PACKAGES[:-1]
COLCON = Path(sys.executable).parent / "colcon"


def console_scripts(package: str) -> list[str]:
    """Console-script names declared in the package's setup.py."""
    text = (REPO / "src" / package / "setup.py").read_text()
    return re.findall(r"[\"'](\w+)\s*=\s*[\w.]+:\w+[\"']", text)


@pytest.fixture(scope="module")
def install(tmp_path_factory: pytest.TempPathFactory) -> Path:
    """Build the repository once into a temporary build/install/log base."""
    if not COLCON.exists():
        pytest.skip(f"colcon not installed next to {sys.executable}")
    base = tmp_path_factory.mktemp("colcon")
    result = subprocess.run(
        [
            str(COLCON), "--log-base", str(base / "log"), "build",
            "--base-paths", "src",
            "--build-base", str(base / "build"),
            "--install-base", str(base / "install"),
            "--event-handlers", "console_direct-",
        ],
        cwd=REPO,
        capture_output=True,
        text=True,
        timeout=300,
    )
    assert result.returncode == 0, result.stdout[-3000:] + result.stderr[-3000:]
    return base / "install"


def test_all_packages_are_built(install: Path) -> None:
    """Every package has its install prefix with the colcon package marker."""
    for package in PACKAGES:
        assert (install / package / "share" / "colcon-core" / "packages" / package).is_file()


@pytest.mark.parametrize("package", PACKAGES)
def test_ament_index_marker_and_package_xml(install: Path, package: str) -> None:
    """The ament index knows the package and share/<pkg>/package.xml is installed."""
    prefix = install / package
    assert (prefix / "share" / "ament_index" / "resource_index" / "packages" / package).is_file()
    installed = prefix / "share" / package / "package.xml"
    assert installed.read_text() == (REPO / "src" / package / "package.xml").read_text()


@pytest.mark.parametrize("package", PACKAGES)
def test_console_scripts_are_in_lib_pkg(install: Path, package: str) -> None:
    """Every console script is an executable in lib/<pkg>/, where ros2 run looks."""
    for script in console_scripts(package):
        path = install / package / "lib" / package / script
        assert path.is_file() and os.access(path, os.X_OK), path


def test_expected_executables_are_declared() -> None:
    """The five nodes and the five tools are console scripts of their packages."""
    assert set(console_scripts("cipm_planner")) == {"planner_node", "ik_node"}
    assert set(console_scripts("cipm_sim_bridge")) == {
        "sim_bridge_node", "energy_monitor_node", "state_publisher_node",
    }
    assert set(console_scripts("cipm_tools")) == {
        "cipm_walk", "cipm_record", "cipm_report", "cipm_experiment", "cipm_bag_recover",
    }


def test_config_and_launch_files_are_installed(install: Path) -> None:
    """share/cipm_bringup holds every config/*.yaml and the launch file, unchanged."""
    share = install / "cipm_bringup" / "share" / "cipm_bringup"
    sources = sorted((REPO / "config").glob("*.yaml"))
    assert sources
    for source in sources:
        assert (share / "config" / source.name).read_text() == source.read_text()
    assert {p.name for p in (share / "config").glob("*.yaml")} == {p.name for p in sources}
    launch = REPO / "src" / "cipm_bringup" / "launch" / "walk.launch.py"
    assert (share / "launch" / "walk.launch.py").read_text() == launch.read_text()


def test_config_is_installed_once(install: Path) -> None:
    """No package but cipm_bringup installs a YAML file (one installed copy of config/)."""
    for package in PYTHON_PACKAGES:
        assert not list((install / package / "share").rglob("*.yaml")), package


def test_urdf_is_installed(install: Path) -> None:
    """The robot URDF is in share/cipm_core/urdf and in the Python package."""
    source = REPO / "src" / "cipm_core" / "cipm_core" / "robot" / "urdf" / "cipm_biped.urdf"
    installed = install / "cipm_core" / "share" / "cipm_core" / "urdf" / "cipm_biped.urdf"
    assert installed.read_text() == source.read_text()
    site = list((install / "cipm_core" / "lib").glob("python3*/site-packages"))
    assert site and (site[0] / "cipm_core" / "robot" / "urdf" / "cipm_biped.urdf").is_file()


def test_installed_packages_import_from_the_install(install: Path) -> None:
    """With the install's site-packages first on the path, the packages import from there."""
    paths = [
        str(next((install / p / "lib").glob("python3*/site-packages"))) for p in PYTHON_PACKAGES
    ]
    code = (
        "import cipm_msgs_py.names, cipm_core.energy, cipm_tools.report;"
        "print(cipm_msgs_py.names.__file__);print(cipm_core.energy.__file__);"
        "print(cipm_tools.report.__file__)"
    )
    env = dict(os.environ, PYTHONPATH=os.pathsep.join(paths))
    out = subprocess.run(
        [sys.executable, "-c", code], env=env, capture_output=True, text=True, timeout=60
    )
    assert out.returncode == 0, out.stderr
    for line in out.stdout.split():
        assert Path(line).resolve().is_relative_to(install.resolve()), line


def test_runner_resolves_executables_from_the_install(install: Path) -> None:
    """find_executable finds the colcon-installed node under lib/<pkg>/."""
    from cipm_tools.runner import find_config_dir, find_executable

    path = find_executable("cipm_sim_bridge", "energy_monitor_node", install_base=install)
    assert path == install / "cipm_sim_bridge" / "lib" / "cipm_sim_bridge" / "energy_monitor_node"
    assert find_config_dir(install) == (
        install / "cipm_bringup" / "share" / "cipm_bringup" / "config"
    )
