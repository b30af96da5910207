"""`colcon build` of the repository installs the three ament_python packages correctly."""

from __future__ import annotations

import os
import re
import subprocess
import sys
from pathlib import Path

import pytest

REPO = Path(__file__).resolve().parents[2]
PACKAGES = ("cipm_planner", "cipm_msgs_py", "cipm_sim_bridge")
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
    """The four nodes and the runner are console scripts."""
    assert set(console_scripts("cipm_planner")) >= {"planner_node", "ik_node"}
    assert set(console_scripts("cipm_sim_bridge")) >= {
        "sim_bridge_node", "energy_monitor_node", "cipm_walk",
    }


def test_config_and_launch_files_are_installed(install: Path) -> None:
    """share/cipm_sim_bridge holds every config/*.yaml and the launch file, unchanged."""
    share = install / "cipm_sim_bridge" / "share" / "cipm_sim_bridge"
    sources = sorted((REPO / "config").glob("*.yaml"))
    assert sources
    for source in sources:
        assert (share / "config" / source.name).read_text() == source.read_text()
    launch = REPO / "src" / "cipm_sim_bridge" / "launch" / "walk.launch.py"
    assert (share / "launch" / "walk.launch.py").read_text() == launch.read_text()


def test_planner_config_is_installed(install: Path) -> None:
    """share/cipm_planner/config holds the planner presets (config/planner*.yaml)."""
    share = install / "cipm_planner" / "share" / "cipm_planner" / "config"
    expected = {p.name for p in (REPO / "config").glob("planner*.yaml")}
    assert {p.name for p in share.glob("*.yaml")} == expected


def test_urdf_is_installed(install: Path) -> None:
    """The robot URDF is in share/cipm_planner/urdf and in the Python package."""
    source = REPO / "src" / "cipm_planner" / "cipm_planner" / "robot" / "urdf" / "cipm_biped.urdf"
    installed = install / "cipm_planner" / "share" / "cipm_planner" / "urdf" / "cipm_biped.urdf"
    assert installed.read_text() == source.read_text()
    site = list((install / "cipm_planner" / "lib").glob("python3*/site-packages"))
    assert site and (site[0] / "cipm_planner" / "robot" / "urdf" / "cipm_biped.urdf").is_file()


def test_installed_packages_import_from_the_install(install: Path) -> None:
    """With the install's site-packages first on the path, the packages import from there."""
    paths = [str(next((install / p / "lib").glob("python3*/site-packages"))) for p in PACKAGES]
    code = (
        "import cipm_msgs_py.names, cipm_sim_bridge.energy, cipm_planner.robot;"
        "print(cipm_msgs_py.names.__file__);print(cipm_sim_bridge.energy.__file__)"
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
    from cipm_sim_bridge.runner import find_config_dir, find_executable

    path = find_executable("cipm_sim_bridge", "energy_monitor_node", install_base=install)
    assert path == install / "cipm_sim_bridge" / "lib" / "cipm_sim_bridge" / "energy_monitor_node"
    assert find_config_dir(install) == (
        install / "cipm_sim_bridge" / "share" / "cipm_sim_bridge" / "config"
    )
