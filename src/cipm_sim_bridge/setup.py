from setuptools import find_packages, setup

package_name = "cipm_sim_bridge"

setup(
    name=package_name,
    version="0.1.0",
    packages=find_packages(exclude=["test"]),
    data_files=[
        ("share/ament_index/resource_index/packages", ["resource/" + package_name]),
        ("share/" + package_name, ["package.xml"]),
    ],
    install_requires=["setuptools"],
    zip_safe=False,
    maintainer="cipm maintainers",
    maintainer_email="maintainers@cipm.example.org",
    description=(
        "PyBullet and MuJoCo backends, balance stabiliser, the simulator bridge node, the energy"
        " monitor node and the state publisher node (/tf) of cipm."
    ),
    license="Apache-2.0",
    entry_points={
        "console_scripts": [
            "sim_bridge_node = cipm_sim_bridge.sim_bridge_node:main",
            "energy_monitor_node = cipm_sim_bridge.energy_monitor_node:main",
            "state_publisher_node = cipm_sim_bridge.state_publisher_node:main",
        ],
    },
)
