"""Running the suite's nodes as separate processes over DDS, and listening to them.

Each run gets its own ROS_DOMAIN_ID and stays on localhost. The listener is an rclpy node in the
test process, in its own context, spun in a background thread; tests wait on its events, never
on fixed sleeps.
"""

from __future__ import annotations

import itertools
import os
import subprocess
import threading
import time
from collections.abc import Callable, Iterator, Mapping
from contextlib import contextmanager
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import numpy as np
import yaml
from rclpy.qos import QoSProfile

from dea_controller.experiments.processes import NodeProcess, find_executable
from dea_controller.experiments.run_monitor import BackgroundNode
from dea_controller.laws.catalogue import CONTROLLER_EXECUTABLES
from dea_interfaces.contract import (
    CONTROLLER_STATE_TOPIC,
    DISPLACEMENT_TOPIC,
    REFERENCE_TOPIC,
    VOLTAGE_COMMAND_TOPIC,
    stamp_to_ns,
)
from dea_interfaces.msg import ControllerState, Displacement, Reference, VoltageCommand
from dea_interfaces.qos import REFERENCE_QOS

_domains = itertools.count(0)
DEEP = QoSProfile(depth=5000)  # a listener must not lose samples while the loop runs


def _domain_range() -> range:
    """The ROS_DOMAIN_IDs this session may use: 1..100, or ``DEA_TEST_DOMAINS`` ("51-100"), so
    that two test sessions at once (CI's other interpreters) never share a domain.

    Under pytest-xdist each worker takes a slice of its own (``PYTEST_XDIST_WORKER`` "gwN" of
    ``PYTEST_XDIST_WORKER_COUNT``), so that tests running at once never share one either.
    """
    text = os.environ.get("DEA_TEST_DOMAINS", "1-100")
    first, _, last = text.partition("-")
    try:
        domains = range(int(first), int(last) + 1)
    except ValueError:
        domains = range(0)
    if not domains or domains.start < 0 or domains.stop > 102:
        msg = f"DEA_TEST_DOMAINS must be 'first-last' within 0-101, got {text!r}"
        raise ValueError(msg)
    worker = os.environ.get("PYTEST_XDIST_WORKER", "")
    if worker.startswith("gw"):
        workers = int(os.environ.get("PYTEST_XDIST_WORKER_COUNT", "1"))
        size = len(domains) // workers
        if size < 2:
            msg = f"{len(domains)} ROS domains cannot be shared out over {workers} workers"
            raise ValueError(msg)
        start = domains.start + int(worker[2:]) * size
        domains = range(start, start + size)
    return domains


PORTS_PER_DOMAIN = 52  # 2000-7399 (see free_udp_port) shared out over the domains 0-101


def udp_port_range() -> range:
    """The loopback UDP ports this session may bind: a slice of 2000-7399 in proportion to its
    domains, so that sessions with disjoint domains (CI's) never race for the same port."""
    domains = _domain_range()
    return range(2000 + domains.start * PORTS_PER_DOMAIN, 2000 + domains.stop * PORTS_PER_DOMAIN)


def new_domain_id() -> int:
    """A ROS_DOMAIN_ID no other run of this test session uses (in :func:`_domain_range`)."""
    domains = _domain_range()
    return domains[(os.getpid() * 7 + next(_domains)) % len(domains)]


def stamp_ns(msg: Any) -> int:
    """The header stamp of ``msg``, ns."""
    return stamp_to_ns(msg.header.stamp)


@dataclass
class Listener:
    """Everything seen on the loop's four topics, by arrival."""

    displacement: list[tuple[int, float]] = field(default_factory=list)
    reference: list[tuple[int, float]] = field(default_factory=list)
    command: list[tuple[int, float]] = field(default_factory=list)
    state: list[ControllerState] = field(default_factory=list)
    condition: Callable[[Listener], bool] | None = None
    done: threading.Event = field(default_factory=threading.Event)
    lock: threading.Lock = field(default_factory=threading.Lock)

    def check(self) -> None:
        if self.condition is not None and self.condition(self):
            self.done.set()

    def wait(self, condition: Callable[[Listener], bool], timeout: float) -> bool:
        """Block until ``condition(listener)`` holds (checked on every message) or timeout."""
        with self.lock:
            self.condition = condition
            self.done.clear()
            self.check()
        return self.done.wait(timeout)

    def latest_stamp(self) -> int:
        """The newest sample stamp seen on any topic, ns (-1 before any): how far the loop got.

        A message re-sent with a stamp seen before (lockstep's plant re-sends a sample whose
        answer is late) is no progress.
        """
        with self.lock:
            stamps = [
                s for topic in (self.displacement, self.reference, self.command) for s, _ in topic
            ]
            stamps += [stamp_ns(state) for state in self.state]
        return max(stamps, default=-1)

    def wait_while_progressing(self, condition: Callable[[Listener], bool], stall: float) -> bool:
        """Block until ``condition(listener)`` holds; give up only once ``stall`` s pass without
        a newer sample stamp (a starved machine slows a lockstep loop, it does not stop it)."""
        before = -2  # (the first window may pass without a message: the nodes start)
        while not self.wait(condition, stall):
            latest = self.latest_stamp()
            if latest == before:
                return False
            before = latest
        return True


ALL_TOPICS = (DISPLACEMENT_TOPIC, REFERENCE_TOPIC, VOLTAGE_COMMAND_TOPIC, CONTROLLER_STATE_TOPIC)


class RosSide(BackgroundNode):
    """An rclpy context, node and executor thread of the test process, on one domain."""

    def __init__(
        self, domain_id: int, listener: Listener, topics: tuple[str, ...] = ALL_TOPICS
    ) -> None:
        super().__init__("test_listener", domain_id)
        self.listener = listener
        n = self.node

        def record(target: list[Any], value: Callable[[Any], Any]) -> Callable[[Any], None]:
            def callback(msg: Any) -> None:
                with listener.lock:
                    target.append(value(msg))
                    listener.check()

            return callback

        subscriptions = {
            DISPLACEMENT_TOPIC: (
                Displacement,
                record(listener.displacement, lambda m: (stamp_ns(m), m.position)),
                DEEP,
            ),
            REFERENCE_TOPIC: (
                Reference,
                record(listener.reference, lambda m: (stamp_ns(m), m.position)),
                REFERENCE_QOS,
            ),
            VOLTAGE_COMMAND_TOPIC: (
                VoltageCommand,
                record(listener.command, lambda m: (stamp_ns(m), m.voltage)),
                DEEP,
            ),
            CONTROLLER_STATE_TOPIC: (ControllerState, record(listener.state, lambda m: m), DEEP),
        }
        for topic in topics:
            msg_type, callback, qos = subscriptions[topic]
            n.create_subscription(msg_type, topic, callback, qos)

    def publisher(self, msg_type: Any, topic: str, qos: QoSProfile = DEEP) -> Any:
        return self.node.create_publisher(msg_type, topic, qos)

    def wait_for_subscribers(self, topic: str, count: int = 1, timeout: float = 30.0) -> None:
        """Poll the ROS graph until ``topic`` has ``count`` subscribers."""
        deadline = time.monotonic() + timeout
        while self.node.count_subscribers(topic) < count:
            if time.monotonic() > deadline:
                msg = f"fewer than {count} subscribers on {topic} after {timeout} s"
                raise TimeoutError(msg)
            time.sleep(0.02)

    def wait_for_publishers(self, topics: list[str], timeout: float = 30.0) -> None:
        """Poll the ROS graph (it has no event to wait on) until each topic has a publisher."""
        deadline = time.monotonic() + timeout
        while not all(self.node.count_publishers(t) > 0 for t in topics):
            if time.monotonic() > deadline:
                msg = f"no publisher on some of {topics} after {timeout} s"
                raise TimeoutError(msg)
            time.sleep(0.02)


@contextmanager
def ros_side(domain_id: int, topics: tuple[str, ...] = ALL_TOPICS) -> Iterator[RosSide]:
    side = RosSide(domain_id, Listener(), topics)
    try:
        yield side
    finally:
        side.close()


@dataclass
class LoopRun:
    """A finished run: what the listener saw and what the nodes logged."""

    listener: Listener
    logs: dict[str, str]
    stats: dict[str, Any] | None
    finished: bool

    def aligned(self) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """(t, displacement, reference) at the stamps of the displacement samples, in order.

        The reference is the one the controller answered each sample against (its
        ControllerState); stamps without a state are left out. Without a subscription to the
        displacement topic, the measurement the state reports is used.
        """
        displacement = dict(self.listener.displacement) or {
            stamp_ns(s): s.measurement for s in self.listener.state
        }
        reference = {stamp_ns(s): s.reference for s in self.listener.state}
        stamps = np.array(sorted(set(displacement) & set(reference)), dtype=np.int64)
        return (
            stamps * 1e-9,
            np.array([displacement[s] for s in stamps]),
            np.array([reference[s] for s in stamps]),
        )


def sweep_cli(*args: str, domain_base: int | None = None) -> subprocess.CompletedProcess[str]:
    """``ros2 run dea_controller sweep`` with ``args`` (on a fresh domain base unless given),
    its output captured."""
    base = new_domain_id() if domain_base is None else domain_base
    return subprocess.run(
        [str(find_executable("dea_controller", "sweep")), *args, "--domain-base", str(base)],
        capture_output=True,
        text=True,
        timeout=300,
        check=False,
    )


def env_for(domain_id: int) -> dict[str, str]:
    return {"ROS_DOMAIN_ID": str(domain_id), "ROS_AUTOMATIC_DISCOVERY_RANGE": "LOCALHOST"}


def run_loop(
    workdir: Path,
    *,
    controller: str,
    frequency: float,
    sim_seconds: float,
    mode: str = "lockstep",
    plant_params: Mapping[str, object] | None = None,
    reference_params: Mapping[str, object] | None = None,
    controller_params: Mapping[str, object] | None = None,
    stall_timeout: float = 60.0,
    listen_to: tuple[str, ...] = ALL_TOPICS,
    composed: bool = False,
) -> LoopRun:
    """plant_sim + reference_generator (sine) + a controller until ``sim_seconds`` of samples,
    or until ``stall_timeout`` s pass without a message on the topics listened to.

    ``composed``: the three as nodes of one process (``composed_loop``), each with the
    parameters it would have alone (a parameter file with a section per node).
    """
    domain = new_domain_id()
    env = env_for(domain)
    sim = mode == "lockstep"
    stats = workdir / f"{controller}_{frequency}_{mode}_stats.json"
    end_ns = round(sim_seconds * 1e9)
    controller_node = CONTROLLER_EXECUTABLES[controller]
    reference = {
        "use_sim_time": sim,
        "frequency": frequency,
        # on the wall clock the trajectory starts with the generator, before the loop does:
        # let it run until stopped
        "duration": sim_seconds + 0.05 if sim else 0.0,
        **(reference_params or {}),
    }
    control = {"use_sim_time": sim, **(controller_params or {})}
    # the plant starts sampling only once the controller and the listener subscribe to it:
    # the listener sees the loop from its first sample
    subscribers = 2 if DISPLACEMENT_TOPIC in listen_to else 1
    plant = {"mode": mode, "stats_file": str(stats), "wait_for_subscribers": subscribers}
    plant.update(plant_params or {})
    with ros_side(domain, listen_to) as side:

        def start(
            package: str, executable: str, params: Mapping[str, object], **how: Any
        ) -> NodeProcess:
            log = workdir / f"{executable}_{domain}.log"
            return NodeProcess(package, executable, params, log_path=log, env=env, **how)

        if composed:
            sections = {"reference_generator": reference, controller_node: control}
            sections["plant_sim"] = plant
            params = workdir / f"composed_loop_{domain}.yaml"
            params.write_text(
                yaml.safe_dump({n: {"ros__parameters": dict(v)} for n, v in sections.items()})
            )
            arguments = ("--controller", controller, "--plant", "sim")
            names = list(sections)
            nodes = [
                start(
                    "dea_controller", "composed_loop", {}, params_file=params, arguments=arguments
                )
            ]
        else:
            nodes = [
                start("dea_controller", "reference_generator", reference),
                start("dea_controller", controller_node, control),
            ]
            names = ["reference_generator", controller_node, "plant_sim"]
            side.wait_for_publishers([t for t in listen_to if t != DISPLACEMENT_TOPIC])
            nodes.append(start("dea_plant_sim", "plant_sim", plant))
        try:
            if sim:
                finished = side.listener.wait_while_progressing(
                    lambda lis: bool(lis.state) and stamp_ns(lis.state[-1]) >= end_ns,
                    stall_timeout,
                )
            else:
                finished = side.listener.wait_while_progressing(
                    lambda lis: len(lis.state) >= sim_seconds * 1000.0, stall_timeout
                )
        finally:
            for node in reversed(nodes):  # the plant first: no samples sent into a dying loop
                node.stop()
        # by node: a composed process's output is each of its nodes'
        logs = {name: nodes[min(i, len(nodes) - 1)].output() for i, name in enumerate(names)}
    import json

    return LoopRun(
        listener=side.listener,
        logs=logs,
        stats=json.loads(stats.read_text()) if stats.exists() else None,
        finished=finished,
    )
