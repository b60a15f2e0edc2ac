"""ament_python package dea_hardware."""

from glob import glob

from setuptools import find_packages, setup

PACKAGE = "dea_hardware"

setup(
    name=PACKAGE,
    version="0.1.0",
    packages=find_packages(exclude=["test"]),
    package_data={PACKAGE: ["py.typed"]},
    data_files=[
        ("share/ament_index/resource_index/packages", [f"resource/{PACKAGE}"]),
        (f"share/{PACKAGE}", ["package.xml", "README.md"]),
        (f"share/{PACKAGE}/config", glob("config/*.yaml")),
    ],
    install_requires=["setuptools"],
    zip_safe=True,
    maintainer="DEA control maintainers",
    maintainer_email="maintainers@dea-control.org",
    description="The DEA rig's driver: high-voltage amplifier out, laser displacement in.",
    license="Apache-2.0",
    entry_points={
        "console_scripts": [
            f"hardware_driver = {PACKAGE}.hardware_driver_node:main",
            f"device_emulator = {PACKAGE}.device_emulator:main",
        ],
    },
)
