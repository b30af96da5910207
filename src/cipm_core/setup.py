from glob import glob

from setuptools import find_packages, setup

package_name = "cipm_core"

setup(
    name=package_name,
    version="0.1.0",
    packages=find_packages(exclude=["test"]),
    data_files=[
        ("share/ament_index/resource_index/packages", ["resource/" + package_name]),
        ("share/" + package_name, ["package.xml"]),
        ("share/" + package_name + "/urdf", glob("cipm_core/robot/urdf/*.urdf")),
    ],
    package_data={package_name: ["robot/urdf/*.urdf"]},
    install_requires=["setuptools"],
    zip_safe=False,
    maintainer="cipm maintainers",
    maintainer_email="maintainers@cipm.example.org",
    description=(
        "The pure cipm library (no ROS): walking patterns, robot model, fairness rule"
        " and energy integration."
    ),
    license="Apache-2.0",
    entry_points={"console_scripts": []},
)
