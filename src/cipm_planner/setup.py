from setuptools import find_packages, setup

package_name = "cipm_planner"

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
    description="The planner and IK nodes of cipm (thin ROS 2 wrappers of cipm_core).",
    license="Apache-2.0",
    entry_points={
        "console_scripts": [
            "planner_node = cipm_planner.planner_node:main",
            "ik_node = cipm_planner.ik_node:main",
        ],
    },
)
