"""ament_python package dea_plant_sim."""

from glob import glob

from setuptools import find_packages, setup

PACKAGE = "dea_plant_sim"

setup(
    name=PACKAGE,
    version="0.1.0",
    packages=find_packages(exclude=["test"]),
    package_data={PACKAGE: ["py.typed"]},
    data_files=[
        ("share/ament_index/resource_index/packages", [f"resource/{PACKAGE}"]),
        (f"share/{PACKAGE}", ["package.xml"]),
        (f"share/{PACKAGE}/config", glob("config/*.yaml")),
    ],
    install_requires=["setuptools"],
    zip_safe=True,
    maintainer="DEA control maintainers",
    maintainer_email="maintainers@dea-control.org",
    description="Simulated planar DEA (eq. 15, Table 1) as a ROS 2 node.",
    license="Apache-2.0",
    entry_points={
        "console_scripts": [f"plant_sim = {PACKAGE}.plant_sim_node:main"],
    },
)
