"""Shared test set-up: the workspace's packages come from install/ (``source env.sh``)."""

import json
import os
import subprocess
import sys
import time
from collections.abc import Callable, Iterator
from pathlib import Path

import pytest
from rosbags.rosbag2 import StoragePlugin, Writer
from rosbags.typesys import Stores, get_types_from_msg, get_typestore

from dea_interfaces.blas_threads import limit_blas_threads

# the tests step the plant in this process, as a node would: with one BLAS thread
limit_blas_threads()

FIGURE = "figure"  # the user_properties key of a line of figures
FIGURES: list[str] = []


class Figures:
    """What a test reports: lines for the suite's summary, carried in the test's result (its
    ``user_properties``), which pytest-xdist sends from the worker that ran it."""

    def __init__(self, item: pytest.Item) -> None:
        self._item = item

    def append(self, line: str) -> None:
        self._item.user_properties.append((FIGURE, line))


def pytest_runtest_logreport(report: pytest.TestReport) -> None:
    if report.when == "call":
        FIGURES.extend(str(value) for name, value in report.user_properties if name == FIGURE)


@pytest.fixture
def report(request: pytest.FixtureRequest) -> Figures:
    """Where a test puts the figures it measured, for the suite's summary."""
    return Figures(request.node)


def pytest_terminal_summary(terminalreporter: pytest.TerminalReporter) -> None:
    if FIGURES:
        terminalreporter.section("closed-loop figures measured by the system tests")
        for line in FIGURES:
            terminalreporter.write_line(line)


@pytest.fixture
def old_displacement_bag(tmp_path: Path) -> Path:
    """A bag (MCAP, written by rosbags) of one /dea/displacement and one /clock message, its
    Displacement of the definition before ``output_stopped`` was added to it."""
    store = get_typestore(Stores.ROS2_JAZZY)
    old = "std_msgs/Header header\nfloat64 position\n"
    store.register(get_types_from_msg(old, "dea_interfaces/msg/Displacement"))
    types = store.types
    stamp = types["builtin_interfaces/msg/Time"](sec=0, nanosec=0)
    header = types["std_msgs/msg/Header"](stamp=stamp, frame_id="laser")
    path = tmp_path / "old_bag"
    with Writer(path, version=9, storage_plugin=StoragePlugin.MCAP) as writer:
        for topic, msgtype, message in (
            (
                "/dea/displacement",
                "dea_interfaces/msg/Displacement",
                {"header": header, "position": 0.0},
            ),
            ("/clock", "rosgraph_msgs/msg/Clock", {"clock": stamp}),
        ):
            connection = writer.add_connection(topic, msgtype, typestore=store)
            data = store.serialize_cdr(types[msgtype](**message), msgtype)
            writer.write(connection, 0, data)
    return path


def _scheduler_address(info: Path, scheduler: subprocess.Popen[bytes], deadline: float) -> str:
    """The address in the scheduler's file, once the file is whole.

    The scheduler writes it once it listens; the file exists before its contents do (a reader
    between the two finds it empty), so it is read until it parses.
    """
    while True:
        assert scheduler.poll() is None, "the Dask scheduler exited"
        assert time.monotonic() < deadline, "the Dask scheduler never came up"
        try:
            return str(json.loads(info.read_text())["address"])
        except (FileNotFoundError, json.JSONDecodeError, KeyError):
            time.sleep(0.05)


@pytest.fixture(scope="session")
def dask_scheduler(tmp_path_factory: pytest.TempPathFactory) -> Iterator[str]:
    """The address of a real Dask cluster: a scheduler and 2 single-threaded worker processes.

    Started once for the session, as a lab would start one (``dask scheduler``, ``dask worker``).
    """
    workers = 2
    dask = Path(sys.executable).with_name("dask")
    info = tmp_path_factory.mktemp("dask") / "scheduler.json"
    env = {**os.environ, "DASK_DISTRIBUTED__WORKER__DAEMON": "False"}
    common = {"stdout": subprocess.DEVNULL, "stderr": subprocess.STDOUT, "env": env}
    scheduler = subprocess.Popen(
        [
            str(dask),
            "scheduler",
            "--host",
            "127.0.0.1",
            "--port",
            "0",
            "--no-dashboard",
            "--scheduler-file",
            str(info),
        ],
        **common,
    )
    processes = [scheduler]
    try:
        address = _scheduler_address(info, scheduler, deadline=time.monotonic() + 60.0)
        processes.append(
            subprocess.Popen(
                [
                    str(dask),
                    "worker",
                    address,
                    "--nworkers",
                    str(workers),
                    "--nthreads",
                    "1",
                    "--no-dashboard",
                    "--host",
                    "127.0.0.1",
                ],
                **common,
            )
        )
        from distributed import Client

        with Client(address, timeout="30s") as client:
            client.wait_for_workers(workers, timeout=120)
        yield address
    finally:
        for process in reversed(processes):
            process.terminate()
            process.wait(timeout=30)


def _transitions(address: str) -> int:
    from distributed import Client

    with Client(address, timeout="30s") as client:
        count: int = client.run_on_scheduler(
            lambda dask_scheduler: dask_scheduler.transition_counter
        )
    return count


@pytest.fixture(scope="session")
def dask_transitions() -> Callable[[str], int]:
    """How many task state transitions the Dask scheduler at an address has made so far.

    It grows with every task the cluster runs: a test compares it before and after a call to
    see the work went to the cluster.
    """
    return _transitions
