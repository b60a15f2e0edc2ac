"""``ros2 run dea_controller sweep`` (and ``make run``): the paper's Table 3 experiment, recorded.

Every run is four processes over DDS on a ROS domain of its own: the recorder, the reference
generator, one controller and the simulated plant (lockstep by default, ``--realtime`` for the
wall clock), or with ``--plant hardware`` the hardware driver in its place (on the wall clock;
the rig, or the device emulator, is configured through ``--params-file``). Each run writes one
bag; e_m and e_rms come from that bag afterwards, as ``ros2 run dea_controller metrics``
computes them. The sweep prints our Table 3 beside the
paper's and writes ``summary.md`` and ``summary.json`` in its folder under ``bags/``, and the
report (:mod:`dea_controller.analysis.report`: the paper's figures and ``report.md``) beside them.
Each run's voltage commands are scored for ringing (:mod:`dea_controller.analysis.ringing`).

``--repeat N`` on the wall clock runs the whole set N times over and first each run once in
lockstep (in ``lockstep/``): the summary gives each controller's median and worst e_m / e_rms
per frequency against its lockstep figure, and how many repetitions rang.

A run whose node fails to start, exits, or stops publishing ends with an error naming the node;
the sweep goes on with the next run. Lockstep runs go ``--jobs`` at once (one per CPU, up to
four, by default), each on a ROS domain of its own: a lockstep run's data do not depend on its
timing, so the table is the same bit for bit. Wall-clock runs go one at a time, and every
process of a run is stopped before the next starts.
"""

from __future__ import annotations

import argparse
import json
import math
import os
import shlex
import subprocess
import sys
import threading
import time
from collections.abc import Callable, Mapping, Sequence
from concurrent.futures import ThreadPoolExecutor
from dataclasses import dataclass, field, replace
from pathlib import Path
from typing import Any, TextIO

from dea_controller.analysis.bag_metrics import (
    APPLIED_VOLTAGE,
    CONTROLLER_STATE,
    DISPLACEMENT,
    REFERENCE,
    TRACKING_ERRORS,
    VOLTAGE_COMMAND,
    bag_metrics,
    live_errors,
    response_notes,
)
from dea_controller.analysis.report import write_report
from dea_controller.experiments.processes import (
    ExecutableNotFoundError,
    NodeProcess,
    realtime_environment,
)
from dea_controller.experiments.run_monitor import RunMonitor
from dea_controller.experiments.sweep_plan import (
    WAVEFORMS,
    RunResult,
    RunSpec,
    pbsmc_verdict,
    plan,
    recorded,
    repetition_markdown,
    repetition_rows,
    summary_json,
    summary_markdown,
)
from dea_controller.laws.catalogue import CONTROLLER_ALIASES, CONTROLLER_EXECUTABLES, CONTROLLERS
from dea_controller.recording.bag_reader import BagError
from dea_controller.recording.recorder_status import RecorderStatus
from dea_interfaces.contract import LOOP_TOPIC_TYPES, TRACKING_ERRORS_TOPIC

# the loop's own topics: a stall on one fails the run; their last stamps mark its end
WATCHED_TOPICS = (DISPLACEMENT, VOLTAGE_COMMAND, CONTROLLER_STATE)
STATUS_PERIOD = 0.25  # s between the recorder's status reports during a sweep
# s a wall-clock node's exit waits for its readers' acknowledgements (the nodes' default is 3):
# the recorder, which yields the CPU to the loop, may be seconds behind when the run ends, and
# what it has not acknowledged is lost with the publisher (over UDP: 18 % of a run with 1 s)
EXIT_ACK_TIMEOUT = 10.0
# s a node has after SIGINT (its acknowledgement wait included) before it is killed
STOP_TIMEOUT = EXIT_ACK_TIMEOUT + 5.0
# lockstep runs at once at most by default (``--jobs``): each is four processes whose ping-pong
# leaves a core idle between hops; 12 x 4 processes starting together would only contend
MAX_JOBS = 4
# --plant: the node that stands for the actuator (same topics), as (package, executable)
PLANT_EXECUTABLES = {
    "sim": ("dea_plant_sim", "plant_sim"),
    "hardware": ("dea_hardware", "hardware_driver"),
}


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


def domain_for(base: int, index: int) -> int:
    """The ROS_DOMAIN_ID of run ``index`` of a sweep from ``base``: 1..100, one per run.

    ROS 2 advises domains up to 101 on Linux: higher ones share ports with the ephemeral range.
    """
    return 1 + (base + index) % 100


def git_commit(directory: Path) -> str:
    """The commit checked out in ``directory`` (``+dirty`` with local changes), or ``unknown``."""
    try:
        commit = subprocess.run(
            ["git", "-C", str(directory), "rev-parse", "HEAD"],
            capture_output=True,
            text=True,
            check=True,
        ).stdout.strip()
        dirty = subprocess.run(
            ["git", "-C", str(directory), "status", "--porcelain", "--untracked-files=no"],
            capture_output=True,
            text=True,
            check=True,
        ).stdout.strip()
    except (OSError, subprocess.CalledProcessError):
        return "unknown"
    return commit + ("+dirty" if dirty else "")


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


class Run:
    """One run's processes, from start to a finished bag."""

    def __init__(
        self,
        spec: RunSpec,
        bag: Path,
        logs: Path,
        domain_id: int,
        options: SweepOptions,
        custom_data: dict[str, str],
        progress: Callable[[float], None],
        interrupted: threading.Event | None = None,
    ) -> None:
        """Prepare the run; :meth:`execute` runs it (no node starts once ``interrupted`` is set)."""
        self.spec = spec
        self.bag = bag
        self.logs = logs
        self.domain_id = domain_id
        self.options = options
        self.custom_data = custom_data
        self.progress = progress
        self.interrupted = interrupted
        self.sim = options.mode == "lockstep"
        self.plant = PLANT_EXECUTABLES[options.plant]
        self.nodes: dict[str, NodeProcess] = {}
        self.stats_file = logs / f"{spec.name}_plant_stats.json"
        # what the generator and the controller published, and what the recorder wrote,
        # written by them at exit
        # a step has no period to measure live
        self.monitored = options.monitor and spec.waveform != "step"
        watchers = ("tracking_monitor",) if self.monitored else ()
        self.node_stats = {
            node: logs / f"{spec.name}_{node}_stats.json"
            for node in (
                "reference_generator",
                CONTROLLER_EXECUTABLES[spec.controller],
                "recorder",
                *watchers,
            )
        }

    def _start(self, package: str, executable: str, parameters: dict[str, object]) -> None:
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
        try:
            self.nodes[executable] = NodeProcess(
                package,
                executable,
                parameters,
                log_path=self.logs / f"{self.spec.name}_{executable}.log",
                env=env,
                params_file=self.options.params_file,
                launcher=self.options.launchers.get(executable, ()),
            )
        except ExecutableNotFoundError as error:
            raise RunFailedError(f"{executable} cannot start: {error}") from error

    def _check_processes(
        self, finished_ok: tuple[str, ...] = (), waiting: str | None = None
    ) -> None:
        """Raise if a node has exited (``finished_ok`` may exit with status 0).

        ``waiting``: what the sweep was waiting for, if anything (:func:`exit_reason`).
        """
        for name, node in self.nodes.items():
            status = node.returncode
            if status is None or (status == 0 and name in finished_ok):
                continue
            raise RunFailedError(f"{name} {exit_reason(status, waiting)}: {_tail(node)}")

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
        self._start_controller_side(monitor, controller)
        self._start_plant(monitor)
        self._follow(monitor, controller)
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

    def _start_controller_side(self, monitor: RunMonitor, controller: str) -> None:
        """The reference generator and the controller, once the recorder hears them."""
        spec, sim, priority = self.spec, self.sim, self._priority
        # a step's level, height and time come from the parameters file (saturating_step.yaml)
        shape: dict[str, float] = {}
        if spec.waveform == "sine":
            shape = {"frequency": spec.frequency}
        elif spec.waveform == "triangle":
            shape = {"period": spec.period}
        self._start(
            "dea_controller",
            "reference_generator",
            {
                "use_sim_time": sim,
                "waveform": spec.waveform,
                **shape,
                "duration": spec.duration + self.options.reference_lead if sim else 0.0,
                "stats_file": str(self.node_stats["reference_generator"]),
                **priority,
            },
        )
        self._start(
            "dea_controller",
            controller,
            {"use_sim_time": sim, "stats_file": str(self.node_stats[controller]), **priority},
        )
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
                    "period": spec.period,
                    "use_sim_time": sim,
                    "stats_file": str(self.node_stats["tracking_monitor"]),
                },
            )
            self._wait(
                monitor,
                "the recorder hears no publisher of the tracking errors",
                lambda s: s.publishers.get(TRACKING_ERRORS, 0) > 0,
                "tracking_monitor",
            )
        # the bag describes the run with its nodes' parameters: asked for while they run
        self._wait(
            monitor,
            "the recorder has not got the reference generator's and the controller's parameters",
            lambda s: {"reference_generator", controller} <= set(s.parameters),
            "recorder",
        )

    def _start_plant(self, monitor: RunMonitor) -> None:
        """The plant (or the driver): it starts sampling once the loop's other ends match."""
        spec, sim, priority = self.spec, self.sim, self._priority
        package, executable = self.plant
        mode = {"mode": self.options.mode} if self.options.plant == "sim" else {}
        self._start(
            package,
            executable,
            {
                **mode,
                "stats_file": str(self.stats_file),
                # the controller, the recorder (and the monitor: from the first sample on)
                "wait_for_subscribers": 3 if self.monitored else 2,
                # on the wall clock one period more: the loop starts mid-period
                "duration": spec.duration if sim else spec.duration + spec.period,
                **priority,
            },
        )
        # the plant ends its run by itself: its parameters must be in before it does
        self._wait(
            monitor,
            f"the recorder has not got {executable}'s parameters",
            lambda s: executable in s.parameters,
            "recorder",
        )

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


def default_jobs() -> int:
    """Lockstep runs at once by default: one per CPU, up to ``MAX_JOBS``."""
    return max(1, min(os.cpu_count() or 1, MAX_JOBS))


def run_sweep(
    runs: Sequence[RunSpec],
    sweep_dir: Path,
    options: SweepOptions,
    *,
    domain_base: int | None = None,
    out: TextIO = sys.stdout,
    jobs: int = 1,
) -> list[RunResult]:
    """Run each of ``runs``, one bag each in ``sweep_dir``; a failed run does not stop the rest.

    ``jobs`` runs at once, each on its own ROS domain (lockstep only: a lockstep run's data do
    not depend on its timing, so they are those of one run at a time; a wall-clock run shares
    the machine with nothing). The results, and what is printed, keep the order of ``runs``.
    ValueError for ``jobs`` below 1, or above 1 on the wall clock.
    """
    if jobs < 1:
        msg = f"jobs must be >= 1, got {jobs}"
        raise ValueError(msg)
    if jobs > 1 and options.mode != "lockstep":
        msg = "wall-clock runs go one at a time (a second run would take the loop's CPU)"
        raise ValueError(msg)
    sweep_dir.mkdir(parents=True, exist_ok=True)
    logs = sweep_dir / "logs"
    logs.mkdir(exist_ok=True)
    base = os.getpid() if domain_base is None else domain_base
    commit = git_commit(Path.cwd())
    interactive = out.isatty() and jobs == 1  # one progress bar at a time
    interrupted = threading.Event()
    active: set[Run] = set()
    guard = threading.Lock()

    def label_of(index: int, spec: RunSpec) -> str:
        label = f"[{index + 1}/{len(runs)}] {spec.controller} {spec.waveform}"
        label += "" if spec.waveform == "step" else f" {spec.frequency:g} Hz"
        return label + (f" #{spec.repetition}" if spec.repetition else "")

    def execute(index: int, spec: RunSpec) -> RunResult:
        label = label_of(index, spec)

        def progress(fraction: float, label: str = label) -> None:
            if interactive:
                bar = "#" * round(fraction * 30)
                out.write(f"\r{label} [{bar:<30}] {fraction:4.0%}")
                out.flush()

        bag = sweep_dir / spec.name
        result = RunResult(spec=spec, bag=str(bag))
        custom = {
            "controller": spec.controller,
            "waveform": spec.waveform,
            "frequency": f"{spec.frequency:g}",
            "mode": options.mode,
            "plant": options.plant,
            "git_commit": commit,
        }
        run = Run(spec, bag, logs, domain_for(base, index), options, custom, progress, interrupted)
        start = time.monotonic()
        with guard:
            active.add(run)
        monitor = RunMonitor(run.domain_id)
        try:
            run.execute(monitor)
        except RunFailedError as error:
            result.error = str(error)
        finally:
            run.stop_all()
            monitor.close()
            with guard:
                active.discard(run)
        _measure(run, result)
        result.wall_time = time.monotonic() - start
        return result

    results: list[RunResult] = []
    if jobs == 1:
        for index, spec in enumerate(runs):
            results.append(execute(index, spec))
            if interactive:
                out.write("\r\033[K")
            _report(label_of(index, spec), results[-1], out)
        return results
    with ThreadPoolExecutor(jobs, thread_name_prefix="sweep_run") as pool:
        futures = [pool.submit(execute, index, spec) for index, spec in enumerate(runs)]
        try:
            for index, (spec, future) in enumerate(zip(runs, futures, strict=True)):
                results.append(future.result())
                _report(label_of(index, spec), results[-1], out)
        except KeyboardInterrupt:
            # no run starts a node from now on; the runs under way fail at once with their
            # nodes stopped, and the pool's exit waits for them
            interrupted.set()
            for future in futures:
                future.cancel()
            with guard:
                for run in list(active):
                    run.stop_all()
            raise
    return results


def _measure(run: Run, result: RunResult) -> None:
    """Fill ``result`` from the run's stats files and, if it completed, from its bag."""
    result.published = run.published()
    result.on_time = run.on_time()
    if result.error is not None:
        return
    try:
        metrics = bag_metrics(run.bag, with_ringing=True)
    except BagError as error:
        result.error = f"metrics: {error}"
        return
    result.e_m, result.e_rms = metrics.e_m, metrics.e_rms
    result.samples = metrics.samples
    if metrics.ringing is not None:
        result.ringing, result.rings = metrics.ringing.score, metrics.ringing.rings
    result.overshoot, result.settling_time = metrics.overshoot, metrics.settling_time
    result.peak_after, result.recovery_time = metrics.peak_after, metrics.recovery_time
    # topics the recorder subscribed that nobody published on are left out
    result.written = {t: n for t, n in metrics.messages.items() if n}
    if run.monitored and (live := live_errors(run.bag)) is not None:
        result.live_e_m, result.live_e_rms = live


def _report(label: str, result: RunResult, out: TextIO) -> None:
    """One line per finished run: its figures, or why it failed."""
    paper = result.spec.paper()
    if result.error:
        on_time = "" if result.on_time is None else f" ({result.on_time:.1%} on time)"
        out.write(f"{label}: FAILED after {result.wall_time:.1f} s{on_time}: {result.error}\n")
    else:
        ringing = "unscored" if result.ringing is None else f"{result.ringing:.2f} %"
        ringing += " (RINGS)" if result.rings else ""
        out.write(
            f"{label}: e_m {result.e_m:.2f} %, e_rms {result.e_rms:.2f} %"
            + (f" (paper {paper[0]:.2f} / {paper[1]:.2f})" if paper else "")
            + "".join(f", {note}" for note in response_notes(result))
            + (
                f", live {result.live_e_m:.2f} / {result.live_e_rms:.2f} (tracking_monitor)"
                if result.live_e_m is not None and result.live_e_rms is not None
                else ""
            )
            + f", ringing {ringing}, "
            + ("" if result.on_time is None else f"{result.on_time:.1%} on time, ")
            + f"{result.samples} samples, "
            + f"{result.wall_time:.1f} s; {recorded(result)}\n"
        )
    out.flush()


def _parser() -> argparse.ArgumentParser:
    parser = argparse.ArgumentParser(
        prog="sweep",
        description=(
            "Run the paper's Table 3 experiment (or part of it) against the simulated DEA, one "
            "bag per run, and print our e_m / e_rms beside the paper's."
        ),
    )
    parser.add_argument(
        "--controllers",
        nargs="+",
        default=list(CONTROLLERS),
        choices=(*CONTROLLERS, *CONTROLLER_ALIASES),
        help=f"default: all ({' '.join(CONTROLLERS)}; none is open_loop's former name)",
    )
    parser.add_argument(
        "--frequencies",
        nargs="+",
        type=float,
        help="Hz (default: 0.1 0.5 1 4 for sines; 1/12 and 1/1.2 for triangles)",
    )
    parser.add_argument(
        "--waveform",
        default="sine",
        choices=WAVEFORMS,
        help="step: the reference generator's step, as --params-file gives it (e.g. "
        "dea_controller's config/saturating_step.yaml), one run per controller, no frequencies",
    )
    parser.add_argument(
        "--duration",
        type=float,
        help="s per run (default: 2 periods at 0.1 Hz, 3 at 0.5-1 Hz, >= 2 s measured)",
    )
    parser.add_argument(
        "--realtime", action="store_true", help="run on the wall clock instead of lockstep"
    )
    parser.add_argument(
        "--repeat",
        type=int,
        default=1,
        metavar="N",
        help="run every run N times (on the wall clock; each run once in lockstep first, to "
        "compare against)",
    )
    parser.add_argument(
        "--plant",
        default="sim",
        choices=tuple(PLANT_EXECUTABLES),
        help="sim: dea_plant_sim plant_sim; hardware: dea_hardware hardware_driver, configured "
        "by --params-file (implies --realtime)",
    )
    parser.add_argument(
        "--realtime-priority",
        type=int,
        default=0,
        help=(
            "1-99: SCHED_FIFO for the reference generator, the controller and the plant (for "
            "--realtime); 0 = off"
        ),
    )
    parser.add_argument(
        "--params-file", type=Path, help="ROS parameter YAML file given to every node"
    )
    parser.add_argument(
        "--output", type=Path, help="the sweep's folder (default bags/sweep_<date>-<time>)"
    )
    parser.add_argument(
        "--domain-base",
        type=int,
        help="run i uses ROS_DOMAIN_ID 1 + (base + i) %% 100 (default base: the process id)",
    )
    parser.add_argument(
        "--on",
        action="append",
        default=[],
        metavar="EXECUTABLE=COMMAND",
        help="start EXECUTABLE under COMMAND (e.g. hardware_driver='ip netns exec rig'): a node "
        "on another host; COMMAND must pass on the environment and exec the node",
    )
    parser.add_argument(
        "--monitor",
        action="store_true",
        help="a tracking_monitor in every run: e_m / e_rms live, period by period, on "
        "dea/tracking_errors, recorded in the bag and printed beside the bag's figures",
    )
    parser.add_argument(
        "--jobs",
        type=int,
        metavar="N",
        help="lockstep runs at once, each on its own ROS domain (default: one per CPU, up to "
        f"{MAX_JOBS}); the wall clock runs one at a time",
    )
    parser.add_argument(
        "--stall-timeout",
        type=float,
        default=SweepOptions.stall_timeout,
        help="s without a message on a loop topic before a run is failed",
    )
    return parser


def _write_up(
    results: Sequence[RunResult],
    sweep_dir: Path,
    options: SweepOptions,
    waveform: str,
    elapsed: float,
    lockstep: Sequence[RunResult] = (),
) -> int:
    """summary.md, summary.json and the report; printed too. The exit status of the sweep.

    A sweep with repetitions is summarised by :func:`repetition_markdown` against its
    ``lockstep`` runs, whose own Table 3 follows it.
    """
    where = "in simulation" if options.plant == "sim" else "on the hardware driver"
    title = f"Table 3 {where} ({options.mode}, {waveform})"
    repeated = any(r.spec.repetition for r in results)
    rows = repetition_rows(results, lockstep) if repeated else []
    if repeated:
        markdown = repetition_markdown(rows, f"{title}, repeated")
        if lockstep:
            markdown += "\n" + summary_markdown(
                lockstep, f"Table 3 in simulation (lockstep, {waveform})"
            )
    else:
        markdown = summary_markdown(results, title)
    verdict = pbsmc_verdict(lockstep if repeated else results)
    footer = (f"\n{verdict}\n" if verdict else "") + (
        f"\n{len(results)} runs in {elapsed:.0f} s; bags and node logs in {sweep_dir}; recompute "
        f"with `ros2 run dea_controller metrics {sweep_dir}`.\n"
    )
    (sweep_dir / "summary.md").write_text(markdown + footer, encoding="utf-8")
    info = {
        "mode": options.mode,
        "plant": options.plant,
        "waveform": waveform,
        "params_file": str(options.params_file) if options.params_file else None,
        "git_commit": git_commit(Path.cwd()),
        "wall_time": elapsed,
    }
    summary = summary_json(results, info)
    if repeated:
        summary["repetitions"] = [row.as_dict() for row in rows]
        summary["lockstep_runs"] = [r.as_dict() for r in lockstep]
    (sweep_dir / "summary.json").write_text(json.dumps(summary, indent=2) + "\n", encoding="utf-8")
    print()
    print(markdown + footer, end="")
    finished = [Path(r.bag) for r in results if r.error is None]
    if finished:
        try:
            report = write_report(finished, sweep_dir, title)
        except BagError as error:
            print(f"no report: {error}", file=sys.stderr)
            return 1
        print(f"figures and {report.name} (the paper's Figs. 3B, 7-10): {report}")
    return 1 if any(r.error for r in (*results, *lockstep)) else 0


def main(argv: Sequence[str] | None = None) -> int:
    """Entry point of ``sweep``; Ctrl-C stops the run under way (its nodes too) and the sweep."""
    try:
        return _sweep(argv)
    except KeyboardInterrupt:
        print(
            "\nsweep: interrupted; the run under way was stopped, its nodes with it",
            file=sys.stderr,
        )
        return 130


def _sweep(argv: Sequence[str] | None) -> int:
    parser = _parser()
    args = parser.parse_args(argv)
    try:
        runs = plan(args.controllers, args.waveform, args.frequencies, args.duration, args.repeat)
    except ValueError as error:
        parser.error(str(error))
    realtime = args.realtime or args.plant == "hardware"
    if args.repeat > 1 and not realtime:
        parser.error(
            "--repeat is for the wall clock (--realtime or --plant hardware): lockstep "
            "runs are deterministic"
        )
    launchers: dict[str, tuple[str, ...]] = {}
    for item in args.on:
        executable, _, command = item.partition("=")
        if not executable or not command.strip():
            parser.error(f"--on {item!r}: give EXECUTABLE=COMMAND")
        launchers[executable] = tuple(shlex.split(command))
    if args.params_file is not None and not args.params_file.is_file():
        parser.error(f"--params-file {args.params_file}: no such file")
    if args.jobs is not None and args.jobs < 1:
        parser.error(f"--jobs must be >= 1, got {args.jobs}")
    if args.jobs is not None and args.jobs > 1 and realtime:
        parser.error(
            "--jobs is for lockstep: wall-clock runs go one at a time (a second run would "
            "take the loop's CPU)"
        )
    jobs = default_jobs() if args.jobs is None else args.jobs
    options = SweepOptions(
        mode="realtime" if realtime else "lockstep",
        plant=args.plant,
        params_file=args.params_file.absolute() if args.params_file else None,
        stall_timeout=args.stall_timeout,
        realtime_priority=args.realtime_priority,
        monitor=args.monitor,
        launchers=launchers,
    )
    sweep_dir = args.output or Path("bags", time.strftime("sweep_%Y%m%d-%H%M%S"))
    if sweep_dir.exists() and any(sweep_dir.iterdir()):
        parser.error(f"--output {sweep_dir} exists and is not empty")
    start = time.monotonic()
    lockstep: list[RunResult] = []
    if args.repeat > 1:
        once = plan(args.controllers, args.waveform, args.frequencies, args.duration)
        print(f"sweep: {len(once)} runs in lockstep first, bags in {sweep_dir / 'lockstep'}")
        baseline = replace(options, mode="lockstep", plant="sim", realtime_priority=0)
        lockstep = run_sweep(
            once, sweep_dir / "lockstep", baseline, domain_base=args.domain_base, jobs=jobs
        )
    at_once = "" if realtime or jobs == 1 else f", {jobs} at once"
    print(f"sweep: {len(runs)} runs, {options.mode}{at_once}, bags in {sweep_dir}")
    base = None if args.domain_base is None else args.domain_base + len(lockstep)
    results = run_sweep(runs, sweep_dir, options, domain_base=base, jobs=1 if realtime else jobs)
    elapsed = time.monotonic() - start
    return _write_up(results, sweep_dir, options, args.waveform, elapsed, lockstep)


if __name__ == "__main__":
    sys.exit(main())
