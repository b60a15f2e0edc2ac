"""The runs of a sweep, one at a time or ``jobs`` lockstep runs at once, and Ctrl-C among them.

Each run goes on a ROS domain of its own; a failed run does not stop the rest. A lockstep
run's data do not depend on its timing, so lockstep runs may go several at once; wall-clock
runs go one at a time. Ctrl-C starts no further node, stops the nodes of the runs under way
and is raised on to the caller.
"""

from __future__ import annotations

import os
import sys
import threading
import time
from collections.abc import Sequence
from concurrent.futures import ThreadPoolExecutor
from pathlib import Path
from typing import TextIO

from dea_controller.analysis.bag_metrics import bag_metrics, live_errors
from dea_controller.experiments.git_commit import git_commit
from dea_controller.experiments.run_monitor import RunMonitor
from dea_controller.experiments.sweep_plan import RunResult, RunSpec
from dea_controller.experiments.sweep_run import Run, RunFailedError, SweepOptions
from dea_controller.experiments.sweep_summary import report_run
from dea_controller.recording.bag_reader import BagError

# lockstep runs at once at most by default (``--jobs``): each is four processes whose ping-pong
# leaves a core idle between hops; 12 x 4 processes starting together would only contend
MAX_JOBS = 4


def domain_for(base: int, index: int) -> int:
    """The ROS_DOMAIN_ID of run ``index`` of a sweep from ``base``: 1..100, one per run.

    ROS 2 advises domains up to 101 on Linux: higher ones share ports with the ephemeral range.
    """
    return 1 + (base + index) % 100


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
            report_run(label_of(index, spec), results[-1], out)
        return results
    with ThreadPoolExecutor(jobs, thread_name_prefix="sweep_run") as pool:
        futures = [pool.submit(execute, index, spec) for index, spec in enumerate(runs)]
        try:
            for index, (spec, future) in enumerate(zip(runs, futures, strict=True)):
                results.append(future.result())
                report_run(label_of(index, spec), results[-1], out)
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
