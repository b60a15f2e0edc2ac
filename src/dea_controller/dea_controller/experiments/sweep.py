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

This module is the command line; a run is :mod:`~dea_controller.experiments.sweep_run`'s, the
order of the runs and Ctrl-C :mod:`~dea_controller.experiments.sweep_schedule`'s, what is
written and printed :mod:`~dea_controller.experiments.sweep_summary`'s.
"""

from __future__ import annotations

import argparse
import shlex
import sys
import time
from collections.abc import Sequence
from dataclasses import replace
from pathlib import Path

from dea_controller.experiments.sweep_plan import WAVEFORMS, RunResult, plan
from dea_controller.experiments.sweep_run import COMPOSED_NODES, PLANT_EXECUTABLES, SweepOptions
from dea_controller.experiments.sweep_schedule import MAX_JOBS, default_jobs, run_sweep
from dea_controller.experiments.sweep_summary import write_summary
from dea_controller.laws.catalogue import CONTROLLER_ALIASES, CONTROLLERS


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
        "--compose",
        action="store_true",
        help="run the reference generator, the controller and the plant (or the driver) as "
        "nodes of one process (composed_loop) instead of one process each: the same nodes, "
        "topics and bags, with less of the machine",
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
    if args.compose and (composed := sorted(set(launchers) & COMPOSED_NODES)):
        parser.error(
            f"--on {composed[0]}: with --compose it runs inside composed_loop (give "
            "composed_loop=COMMAND to start the loop's process under COMMAND)"
        )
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
        compose=args.compose,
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
    return write_summary(results, sweep_dir, options, args.waveform, elapsed, lockstep)


if __name__ == "__main__":
    sys.exit(main())
