"""ament_python package dea_controller."""

from glob import glob

from setuptools import find_packages, setup

PACKAGE = "dea_controller"

setup(
    name=PACKAGE,
    version="0.1.0",
    packages=find_packages(exclude=["test"]),
    package_data={PACKAGE: ["py.typed", "experiments/latency_profiles/*.json"]},
    data_files=[
        ("share/ament_index/resource_index/packages", [f"resource/{PACKAGE}"]),
        (f"share/{PACKAGE}", ["package.xml"]),
        (f"share/{PACKAGE}/config", glob("config/*.yaml") + glob("config/*.json")),
    ],
    install_requires=["setuptools"],
    zip_safe=True,
    maintainer="DEA control maintainers",
    maintainer_email="maintainers@dea-control.org",
    description="Reference generator and PBSMC / PID / open-loop controllers of a DEA.",
    license="Apache-2.0",
    entry_points={
        "console_scripts": [
            f"reference_generator = {PACKAGE}.nodes.reference_generator_node:main",
            f"pbsmc_controller = {PACKAGE}.nodes.pbsmc_controller_node:main",
            f"pid_controller = {PACKAGE}.nodes.pid_controller_node:main",
            f"open_loop_controller = {PACKAGE}.nodes.open_loop_controller_node:main",
            f"composed_loop = {PACKAGE}.nodes.composed_loop:main",
            f"recorder = {PACKAGE}.recording.recorder_node:main",
            f"tracking_monitor = {PACKAGE}.analysis.tracking_monitor_node:main",
            f"live_view = {PACKAGE}.analysis.live_view_node:main",
            f"recover_bag = {PACKAGE}.recording.recover_cli:recover_main",
            f"play = {PACKAGE}.recording.play_node:main",
            f"bag_info = {PACKAGE}.recording.bag_info_cli:main",
            f"metrics = {PACKAGE}.analysis.metrics_cli:metrics_main",
            f"report = {PACKAGE}.analysis.report:main",
            f"identify = {PACKAGE}.analysis.identify_cli:main",
            f"tune_gains = {PACKAGE}.experiments.tuning:main",
            f"regimes = {PACKAGE}.experiments.regimes_cli:main",
            f"latency_profile = {PACKAGE}.analysis.latency_profile_cli:main",
            f"sweep = {PACKAGE}.experiments.sweep:main",
            f"robustness_map = {PACKAGE}.experiments.robustness:main",
        ],
    },
)
