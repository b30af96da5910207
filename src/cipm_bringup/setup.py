from glob import glob

from setuptools import setup

package_name = "cipm_bringup"

# config/ is a link to the repository's config/, the one source of the YAML files.
setup(
    name=package_name,
    version="0.1.0",
    packages=[],
    data_files=[
        ("share/ament_index/resource_index/packages", ["resource/" + package_name]),
        ("share/" + package_name, ["package.xml"]),
        ("share/" + package_name + "/launch", glob("launch/*.launch.py")),
        ("share/" + package_name + "/config", sorted(glob("config/*.yaml"))),
    ],
    install_requires=["setuptools"],
    zip_safe=False,
    maintainer="cipm maintainers",
    maintainer_email="maintainers@cipm.example.org",
    description="Launch file and parameter YAML files of the cipm walk.",
    license="Apache-2.0",
)
