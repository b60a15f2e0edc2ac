"""One run of a sweep: its node processes over DDS, from their start to a finished bag.

The recorder, the reference generator, one controller (a tracking_monitor too with
``--monitor``) and the plant (the simulated one, or the hardware driver in its place), each on
the run's ROS domain, started in the order that lets the plant's first sample find every
reader. A run whose node fails to start, exits, or stops publishing ends with
:class:`RunFailedError` naming the node; every process of a run is stopped when it ends.
"""

from __future__ import annotations

import json
import math
import os
import threading
import time
from collections.abc import Callable, Mapping
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import yaml

from dea_controller.analysis.bag_metrics import (
    APPLIED_VOLTAGE,
    CONTROLLER_STATE,
    DISPLACEMENT,
    REFERENCE,
    TRACKING_ERRORS,
    VOLTAGE_COMMAND,
)
from dea_controller.experiments.processes import (
    ExecutableNotFoundError,
    NodeProcess,
    realtime_environment,
)
from dea_controller.experiments.run_monitor import RunMonitor, StartGate
from dea_controller.experiments.sweep_plan import RunSpec
from dea_controller.laws.catalogue import CONTROLLER_EXECUTABLES
from dea_controller.recording.recorder_status import RecorderStatus
from dea_interfaces.contract import LOOP_TOPIC_TYPES, TRACKING_ERRORS_TOPIC

# the loop's own topics: a stall on one fails the run; their last stamps mark its end
WATCHED_TOPICS = (DISPLACEMENT, VOLTAGE_COMMAND, CONTROLLER_STATE)
STATUS_PERIOD = 0.1  # s between the recorder's status reports during a sweep
# s a wall-clock node's exit waits for its readers' acknowledgements (the nodes' default is 3):
# the recorder, which yields the CPU to the loop, may be seconds behind when the run ends, and
# what it has not acknowledged is lost with the publisher (over UDP: 18 % of a run with 1 s)
EXIT_ACK_TIMEOUT = 10.0
# s a node has after SIGINT (its acknowledgement wait included) before it is killed
STOP_TIMEOUT = EXIT_ACK_TIMEOUT + 5.0
COMPOSED_LOOP = ("dea_controller", "composed_loop")  # --compose: the loop's nodes' process
# --plant: the node that stands for the actuator (same topics), as (package, executable)
PLANT_EXECUTABLES = {
    "sim": ("dea_plant_sim", "plant_sim"),
    "hardware": ("dea_hardware", "hardware_driver"),
}
# the nodes composed_loop runs as one process (--compose)
COMPOSED_NODES = frozenset(
    {"reference_generator", *CONTROLLER_EXECUTABLES.values()}
    | {executable for _, executable in PLANT_EXECUTABLES.values()}
)


class RunFailedError(RuntimeError):
    """A run that could not complete; the message names the node and says what happened."""


@dataclass(frozen=True)
class SweepOptions:
    """How every run of a sweep is run."""

    mode: str = "lockstep"  # or "realtime"
    plant: str = "sim"  # or "hardware" (realtime only)
    params_file: Path | None = None  # a ROS parameter file given to every node
    start_timeout: float = 30.0  # s for a node to come up
    stall_timeout: float = 15.0  # s without a new message on a loop topic = stopped publishing
    reference_lead: float = 1.0  # s of reference published past the run's end (lockstep)
    realtime_priority: int = 0  # SCHED_FIFO priority of the loop's nodes (0 = off)
    monitor: bool = False  # a tracking_monitor per run, its dea/tracking_errors in the bag
    # executable -> the command it is started under (NodeProcess's launcher), e.g.
    # {"hardware_driver": ("ip", "netns", "exec", "rig")}: nodes on other hosts
    launchers: Mapping[str, tuple[str, ...]] = field(default_factory=dict)
    # the reference generator, the controller and the plant as nodes of one process
    # (``composed_loop``) instead of one process each
    compose: bool = False


def _tail(node: NodeProcess, lines: int = 6) -> str:
    text = node.output().strip().splitlines()
    return " | ".join(text[-lines:]) if text else "(no output)"


def exit_reason(status: int, waiting: str | None = None) -> str:
    """How a node's exit with ``status`` fails a run, ``waiting`` what the sweep waited for.

    A node that ends with status 0 during a wait ran to its end before the run got going: a
    plant (or driver) ends its run ``duration`` after its first sample, and a loaded machine
    can keep the recorder from reading its parameters for that long.
    """
    if status == 2:
        return "refused to start"
    if status == 0 and waiting is not None:
        return f"ended its run (status 0) before the sweep could go on: {waiting}"
    return f"exited with status {status}"


def node_stats(path: Path) -> dict[str, Any]:
    """A node's stats file, or nothing if it wrote none (it did not get to exit cleanly)."""
    try:
        stats = json.loads(path.read_text(encoding="utf-8"))
    except (OSError, ValueError):
        return {}
    return stats if isinstance(stats, dict) else {}


def _wait_while_recording(
    monitor: RunMonitor, condition: Callable[[RecorderStatus], bool], stall: float = 5.0
) -> bool:
    """Wait until the recorder's status satisfies ``condition``.

    False if its counts stopped growing for ``stall`` s first: a recorder (or a node it
    records) that is only slow (a loaded machine) is waited for, one that has stopped is not.
    """
    while not condition(monitor.status):
        held = sum(monitor.status.messages.values())

        def moved(status: RecorderStatus, held: int = held) -> bool:
            return condition(status) or sum(status.messages.values()) > held

        if monitor.wait_for_status(moved, timeout=stall) is None:
            return False
    return True


def _wait_until_recorded(
    monitor: RunMonitor, published: dict[str, int], stall: float = 5.0
) -> bool:
    """Wait until the recorder holds every message published (see _wait_while_recording)."""
    return _wait_while_recording(
        monitor,
        lambda status: all(status.messages.get(t, 0) >= n for t, n in published.items()),
        stall,
    )


def _newer_than(reports: int) -> Callable[[RecorderStatus], bool]:
    return lambda status: status.reports > reports


@dataclass(eq=False)  # a run is itself: hashed and compared by identity
class Run:
    """One run's processes, from start to a finished bag; :meth:`execute` runs it.

    No node starts once ``interrupted`` is set.
    """

    spec: RunSpec
    bag: Path
    logs: Path
    domain_id: int
    options: SweepOptions
    custom_data: dict[str, str]
    progress: Callable[[float], None]
    interrupted: threading.Event | None = None
    nodes: dict[str, NodeProcess] = field(default_factory=dict, init=False)  # node -> process
    _gate: StartGate | None = field(default=None, init=False)

    @property
    def sim(self) -> bool:
        """Whether the run is in lockstep (simulated time)."""
        return self.options.mode == "lockstep"

    @property
    def plant(self) -> tuple[str, str]:
        """The plant's (package, executable)."""
        return PLANT_EXECUTABLES[self.options.plant]

    @property
    def monitored(self) -> bool:
        """Whether a tracking monitor runs beside the loop (a step has no period to measure)."""
        return self.options.monitor and self.spec.waveform != "step"

    @property
    def stats_file(self) -> Path:
        """Where the plant writes its loop statistics at exit."""
        return self.logs / f"{self.spec.name}_plant_stats.json"

    @property
    def node_stats(self) -> dict[str, Path]:
        """Where the generator, the controller, the recorder (and the monitor) write theirs."""
        watchers = ("tracking_monitor",) if self.monitored else ()
        nodes = ("reference_generator", CONTROLLER_EXECUTABLES[self.spec.controller], "recorder")
        return {
            node: self.logs / f"{self.spec.name}_{node}_stats.json" for node in (*nodes, *watchers)
        }

    def _start(
        self,
        package: str,
        executable: str,
        parameters: dict[str, object],
        *,
        nodes: tuple[str, ...] = (),
        params_file: Path | None = None,
        arguments: tuple[str, ...] = (),
    ) -> None:
        """Start ``executable``, the process of ``nodes`` (by default, of its namesake node).

        ``params_file``: given after the sweep's own ``--params-file``, so it overrides it.
        """
        if self.interrupted is not None and self.interrupted.is_set():
            raise RunFailedError(f"{executable} not started: the sweep was interrupted")
        env = {
            "ROS_DOMAIN_ID": str(self.domain_id),
            "ROS_AUTOMATIC_DISCOVERY_RANGE": os.environ.get(
                "ROS_AUTOMATIC_DISCOVERY_RANGE", "LOCALHOST"
            ),
            **realtime_environment(0 if self.sim else self.options.realtime_priority),
        }
        if not self.sim:
            parameters = {"exit_ack_timeout": EXIT_ACK_TIMEOUT, **parameters}
        files = [f for f in (self.options.params_file, params_file) if f is not None]
        try:
            process = NodeProcess(
                package,
                executable,
                parameters,
                log_path=self.logs / f"{self.spec.name}_{executable}.log",
                env=env,
                params_file=files,
                launcher=self.options.launchers.get(executable, ()),
                arguments=arguments,
            )
        except ExecutableNotFoundError as error:
            raise RunFailedError(f"{executable} cannot start: {error}") from error
        for node in nodes or (executable,):
            self.nodes[node] = process

    def _check_processes(
        self, finished_ok: tuple[str, ...] = (), waiting: str | None = None
    ) -> None:
        """Raise if a node's process has exited (one of ``finished_ok`` may exit with 0).

        ``waiting``: what the sweep was waiting for, if anything (:func:`exit_reason`).
        """
        processes: dict[NodeProcess, list[str]] = {}
        for name, process in self.nodes.items():
            processes.setdefault(process, []).append(name)
        for process, names in processes.items():
            status = process.returncode
            if status is None or (status == 0 and set(names) & set(finished_ok)):
                continue
            label = " and ".join(names)
            raise RunFailedError(f"{label} {exit_reason(status, waiting)}: {_tail(process)}")

    def _wait(
        self,
        monitor: RunMonitor,
        what: str,
        condition: Callable[[RecorderStatus], bool],
        culprit: str,
    ) -> None:
        """Until the recorder's status satisfies ``condition``; a node exiting meanwhile fails."""
        deadline = time.monotonic() + self.options.start_timeout
        while monitor.wait_for_status(condition, timeout=0.5) is None:
            self._check_processes(waiting=what)
            if time.monotonic() > deadline:
                msg = f"{culprit}: {what} after {self.options.start_timeout:g} s"
                raise RunFailedError(msg)

    def execute(self, monitor: RunMonitor) -> None:
        """Start the nodes, follow the run to its end, stop them, leave a finished bag."""
        controller = CONTROLLER_EXECUTABLES[self.spec.controller]
        self._start_recorder()
        if self.options.compose:
            self._start_composed_loop(monitor, controller)
        else:
            self._start_controller_side(monitor, controller)
            self._start_plant(monitor)
        try:
            self._follow(monitor, controller)
        finally:
            self._close_gate()
        self._stop(monitor, controller)

    def _start_recorder(self) -> None:
        custom = [f"{k}={v}" for k, v in self.custom_data.items()]
        # The recorder, reference and controller at once; the plant once the recorder hears the
        # other two (it holds its first sample until the controller and the recorder subscribe)
        self._start(
            "dea_controller",
            "recorder",
            {
                "output": str(self.bag),
                "custom_data": custom,
                "status_period": STATUS_PERIOD,
                # on the wall clock the loop's nodes come first (the recorder buffers); in
                # lockstep the loop waits for nobody but itself, and a starved recorder lags
                "niceness": 0 if self.sim else 10,
                "stats_file": str(self.node_stats["recorder"]),
                **(
                    {"topics": [*LOOP_TOPIC_TYPES, TRACKING_ERRORS_TOPIC]} if self.monitored else {}
                ),
            },
        )

    @property
    def _priority(self) -> dict[str, object]:
        # the generator, the controller and the plant are the loop: under SCHED_FIFO, all three
        return {"realtime_priority": self.options.realtime_priority}

    def _generator_parameters(self) -> dict[str, object]:
        spec, sim = self.spec, self.sim
        # a step's level, height and time come from the parameters file (saturating_step.yaml)
        shape: dict[str, object] = {}
        if spec.waveform == "sine":
            shape = {"frequency": spec.frequency}
        elif spec.waveform == "triangle":
            shape = {"period": spec.period}
        return {
            "use_sim_time": sim,
            "waveform": spec.waveform,
            **shape,
            "duration": spec.duration + self.options.reference_lead if sim else 0.0,
            "stats_file": str(self.node_stats["reference_generator"]),
            **self._priority,
        }

    def _controller_parameters(self, controller: str) -> dict[str, object]:
        return {
            "use_sim_time": self.sim,
            "stats_file": str(self.node_stats[controller]),
            **self._priority,
        }

    def _plant_parameters(self, gates: int = 0) -> dict[str, object]:
        """The plant's (or the driver's); ``gates``: readers beyond the loop's to wait for."""
        spec, sim = self.spec, self.sim
        mode = {"mode": self.options.mode} if self.options.plant == "sim" else {}
        # the controller, the recorder (and the monitor: from the first sample on)
        readers = 3 if self.monitored else 2
        return {
            **mode,
            "stats_file": str(self.stats_file),
            "wait_for_subscribers": readers + gates,
            # on the wall clock one period more: the loop starts mid-period
            "duration": spec.duration if sim else spec.duration + spec.period,
            **self._priority,
        }

    def _start_controller_side(self, monitor: RunMonitor, controller: str) -> None:
        """The reference generator and the controller, once the recorder hears them."""
        self._start("dea_controller", "reference_generator", self._generator_parameters())
        self._start("dea_controller", controller, self._controller_parameters(controller))
        self._wait_for_controller_side(monitor, controller)
        # the bag describes the run with its nodes' parameters: asked for while they run
        self._wait_for_parameters(monitor, ("reference_generator", controller))

    def _wait_for_controller_side(self, monitor: RunMonitor, controller: str) -> None:
        """Until the recorder hears the reference and the controller; then the monitor.

        With ``--monitor``, the tracking monitor is started once the recorder hears the others.
        """
        self._wait(monitor, "no status from the recorder", lambda s: s.reports > 0, "recorder")
        self._wait(
            monitor,
            "the recorder hears no publisher of the reference",
            lambda s: s.publishers.get(REFERENCE, 0) > 0,
            "reference_generator",
        )
        self._wait(
            monitor,
            "the recorder hears no publisher of the controller's topics",
            lambda s: all(s.publishers.get(t, 0) > 0 for t in (VOLTAGE_COMMAND, CONTROLLER_STATE)),
            controller,
        )
        if self.monitored:
            self._start(
                "dea_controller",
                "tracking_monitor",
                {
                    "period": self.spec.period,
                    "use_sim_time": self.sim,
                    "stats_file": str(self.node_stats["tracking_monitor"]),
                },
            )
            self._wait(
                monitor,
                "the recorder hears no publisher of the tracking errors",
                lambda s: s.publishers.get(TRACKING_ERRORS, 0) > 0,
                "tracking_monitor",
            )

    def _wait_for_parameters(self, monitor: RunMonitor, nodes: tuple[str, ...]) -> None:
        self._wait(
            monitor,
            f"the recorder has not got the parameters of {' and '.join(nodes)}",
            lambda s: set(nodes) <= set(s.parameters),
            "recorder",
        )

    def _start_plant(self, monitor: RunMonitor) -> None:
        """The plant (or the driver), held at its start until the recorder has its parameters.

        It ends its run by itself, ``duration`` after its first sample: a recorder slow to read
        them (a loaded machine, another host) would otherwise find it gone (:class:`StartGate`).
        """
        package, executable = self.plant
        self._start(package, executable, self._plant_parameters(gates=1))
        self._wait_for_parameters(monitor, (executable,))
        self._gate = StartGate(self.domain_id)

    def _start_composed_loop(self, monitor: RunMonitor, controller: str) -> None:
        """The generator, the controller and the plant in one process, held at its start.

        The run starts once the recorder has the three nodes' parameters (:class:`StartGate`).
        """
        plant = self.plant[1]
        sections = {
            "reference_generator": self._generator_parameters(),
            controller: self._controller_parameters(controller),
            plant: self._plant_parameters(gates=1),
        }
        params = self.logs / f"{self.spec.name}_composed_loop.yaml"
        params.write_text(
            yaml.safe_dump({node: {"ros__parameters": v} for node, v in sections.items()}),
            encoding="utf-8",
        )
        self._start(
            *COMPOSED_LOOP,
            {},
            nodes=tuple(sections),
            params_file=params,
            arguments=("--controller", self.spec.controller, "--plant", self.options.plant),
        )
        self._wait_for_controller_side(monitor, controller)
        self._wait_for_parameters(monitor, tuple(sections))
        self._gate = StartGate(self.domain_id)

    def _close_gate(self) -> None:
        if self._gate is not None:
            self._gate.close()
            self._gate = None

    def _stop(self, monitor: RunMonitor, controller: str) -> None:
        """Stop the nodes in the order that leaves the bag with everything published."""
        executable = self.plant[1]
        # The plant finishes by itself; the controller and the generator are stopped once the
        # recorder has the answer to the last sample (in lockstep, as soon as it is written; on
        # the wall clock, once the plant has gone); the recorder last, once it holds everything
        # that was published.
        if not self.sim:
            monitor.wait_for_status(_newer_than(monitor.status.reports), timeout=2.0)
        rest = [self.nodes[name] for name in (controller, "reference_generator")]
        for node in rest:
            node.interrupt()
        for node in [self.nodes[executable], *rest]:
            node.stop(timeout=STOP_TIMEOUT)
        _wait_until_recorded(monitor, self.published())
        if self.monitored:
            # the monitor last: once it has measured the last whole period the samples reach
            # (a monitor that lags behind a loaded machine would otherwise end a period short)
            period_ns = round(self.spec.period * 1e9)

            def measured_all(status: RecorderStatus) -> bool:
                last = status.last_stamp_ns
                return (
                    DISPLACEMENT in last
                    and TRACKING_ERRORS in last
                    and last[TRACKING_ERRORS] + period_ns > last[DISPLACEMENT]
                )

            _wait_while_recording(monitor, measured_all)
            self.nodes["tracking_monitor"].stop(timeout=STOP_TIMEOUT)
            _wait_until_recorded(monitor, self.published())
        status = self.nodes["recorder"].stop(timeout=max(15.0, STOP_TIMEOUT))
        if status != 0:
            msg = f"recorder exited with status {status}: {_tail(self.nodes['recorder'])}"
            raise RunFailedError(msg)

    def _follow(self, monitor: RunMonitor, controller: str) -> None:
        """Wait for the run's end; raise if a node fails or a loop topic stalls.

        The end: in lockstep, the answer to the last sample recorded; on the wall clock, the
        plant gone (it ends its run itself, ``duration`` after its first sample).
        """
        plant_name = self.plant[1]
        owner = {DISPLACEMENT: plant_name, VOLTAGE_COMMAND: controller}
        owner[CONTROLLER_STATE] = controller
        sim, spec = self.sim, self.spec
        last_counts: dict[str, int] = {}
        changed = dict.fromkeys(WATCHED_TOPICS, time.monotonic())
        loop_started: float | None = None
        reports = monitor.status.reports
        plant = self.nodes[plant_name]
        end_ns = round(spec.duration * 1e9)
        while plant.returncode != 0:
            status = monitor.wait_for_status(_newer_than(reports), timeout=1.0) or monitor.status
            self._check_processes(finished_ok=(plant_name, "reference_generator"))
            now = time.monotonic()
            reports = status.reports
            for topic in WATCHED_TOPICS:
                count = status.messages.get(topic, 0)
                if count != last_counts.get(topic):
                    last_counts[topic] = count
                    changed[topic] = now
                    continue
                # before its first message a topic waits for the loop to start (start_timeout:
                # the plant holds its first sample until every endpoint is matched)
                started = count > 0
                allowed = self.options.stall_timeout if started else self.options.start_timeout
                if now - changed[topic] > allowed:
                    what = "stopped publishing" if started else "never published"
                    msg = f"{owner[topic]} {what} {topic}: {count} messages, none for {allowed:g} s"
                    raise RunFailedError(msg)
            if loop_started is None and status.messages.get(DISPLACEMENT, 0) > 0:
                loop_started = now
                self._close_gate()  # the run has started
            if sim:
                done = status.last_stamp_ns.get(DISPLACEMENT, 0) * 1e-9 / spec.duration
            else:
                wall = spec.duration + spec.period
                done = 0.0 if loop_started is None else (now - loop_started) / wall
            self.progress(min(done, 1.0))
            if sim and all(status.last_stamp_ns.get(t, 0) >= end_ns for t in WATCHED_TOPICS):
                return  # the last sample and its answer are in the bag; the plant is finishing

    def stop_all(self) -> None:
        """Stop every process still running (SIGINT, then SIGKILL)."""
        self._close_gate()
        for node in reversed(list(self.nodes.values())):
            node.stop()

    def on_time(self) -> float | None:
        """On the wall clock, the share of samples the loop answered within one period.

        The plant's (or the driver's) own count, from its stats file; None in lockstep, where
        every sample waits for its answer, or if the plant wrote no statistics.
        """
        share = node_stats(self.stats_file).get("within_period") if not self.sim else None
        return float(share) if isinstance(share, (int, float)) and math.isfinite(share) else None

    def published(self) -> dict[str, int]:
        """Messages the nodes say they published, per topic (from the stats files they write)."""
        counts: dict[str, int] = {}
        if stats := node_stats(self.stats_file):
            counts[DISPLACEMENT] = int(stats["samples"]) + int(stats["resent_samples"])
            if applied := int(stats.get("applied_voltages", 0)):  # none in lockstep
                counts[APPLIED_VOLTAGE] = applied
        controller = CONTROLLER_EXECUTABLES[self.spec.controller]
        if stats := node_stats(self.node_stats[controller]):
            counts[VOLTAGE_COMMAND] = int(stats["voltage_commands"])
            counts[CONTROLLER_STATE] = int(stats["states"])
        if stats := node_stats(self.node_stats["reference_generator"]):
            counts[REFERENCE] = int(stats["samples"])
        if self.monitored and (stats := node_stats(self.node_stats["tracking_monitor"])):
            counts[TRACKING_ERRORS] = int(stats["periods"])
        return counts
