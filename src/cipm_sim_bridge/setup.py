from glob import glob

from setuptools import find_packages, setup

package_name = "cipm_sim_bridge"

setup(
    name=package_name,
    version="0.1.0",
    packages=find_packages(exclude=["test"]),
    data_files=[
        ("share/ament_index/resource_index/packages", ["resource/" + package_name]),
        ("share/" + package_name, ["package.xml"]),
        ("share/" + package_name + "/launch", glob("launch/*.launch.py")),
        ("share/" + package_name + "/config", glob("../../config/*.yaml")),
    ],
    install_requires=["setuptools"],
    zip_safe=False,
    maintainer="cipm maintainers",
    maintainer_email="maintainers@cipm.example.org",
    description=(
        "PyBullet bridge for the 12-DOF biped (clock master, joint states with torques)"
        " and the energy monitor."
    ),
    license="Apache-2.0",
    entry_points={
        "console_scripts": [
            "sim_bridge_node = cipm_sim_bridge.sim_bridge_node:main",
            "energy_monitor_node = cipm_sim_bridge.energy_monitor_node:main",
            "cipm_walk = cipm_sim_bridge.runner:main",
            "cipm_record = cipm_sim_bridge.recorder:main",
            "cipm_report = cipm_sim_bridge.report:main",
            "cipm_experiment = cipm_sim_bridge.experiment:main",
        ],
    },
)
