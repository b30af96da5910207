
from setuptools import find_packages, setup

package_name = "cipm_msgs_py"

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
        "The contract of the cipm nodes: names, QoS, joint order, message conversions,"
        " CDR fast path, parameter helpers and node main."
    ),
    license="Apache-2.0",
    entry_points={"console_scripts": []},
)
