from setuptools import find_packages, setup

package_name = "cipm_tools"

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
        "The experiment and tooling layer of cipm: runner, recorder, report, experiment,"
        " offline pipeline and figures."
    ),
    license="Apache-2.0",
    entry_points={
        "console_scripts": [
            "cipm_walk = cipm_tools.runner:main",
            "cipm_record = cipm_tools.recorder:main",
            "cipm_report = cipm_tools.report:main",
            "cipm_experiment = cipm_tools.experiment:main",
            "cipm_bag_recover = cipm_tools.bag_recover:main",
        ],
    },
)
