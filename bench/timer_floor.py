"""The machine's own floor for a wall-clock loop: a process that only wakes on a fixed schedule.

One process per CPU, each pinned to its CPU and doing nothing but sleep to the next instant of
an absolute schedule (period 1/rate) and note how late it woke. No ROS, no DDS, no Python work
between the wakes: what it misses, the machine missed (a descheduled virtual CPU, an
interrupt storm, a timer that fires late), and no loop on that machine can do better. A wake
later than one period is one sample period in which that CPU ran nothing: a loop whose sample or
command was in flight on it then is late, whatever its code. It is the floor that
``loop_bench.py`` sets each wall-clock target against, beside the ping-pong's, and what a lab
can run first on a new machine (as ``cyclictest`` of rt-tests, which a stock install lacks).

Usage: ``python bench/timer_floor.py [--rate 1000] [--seconds 10] [--realtime-priority 50]
[--json]``. Each CPU's figures and the worst CPU's share of wakes within one period are printed
and written to ``bench/results/timer_floor.json`` and ``.md`` (with ``--json``, for another
bench that measures its floor, one JSON object is printed instead and nothing written).
"""

from __future__ import annotations

import argparse
import json
import multiprocessing
import os
import sys
import time
from typing import Any

import numpy as np

from bench_results import Figure, write_results


def wake_lateness(rate: float, seconds: float, priority: int, cpu: int) -> np.ndarray:
    """How late (s) each wake of a process sleeping to a 1/``rate`` s schedule on ``cpu`` was.

    Under SCHED_FIFO at ``priority`` (0: the default scheduler); PermissionError if FIFO is
    refused. The schedule is absolute: a late wake does not move the next deadline.
    """
    os.sched_setaffinity(0, {cpu})
    if priority:
        os.sched_setscheduler(0, os.SCHED_FIFO, os.sched_param(priority))
    period = 1.0 / rate
    late = np.empty(max(1, round(seconds * rate)))
    deadline = time.monotonic() + period
    for i in range(late.size):
        wait = deadline - time.monotonic()
        if wait > 0.0:
            time.sleep(wait)
        late[i] = time.monotonic() - deadline
        deadline += period
    return late


def summary(late: np.ndarray, rate: float) -> dict[str, float]:
    """Share of wakes within one period of their deadline, the lateness quantiles (s), stalls."""
    period = 1.0 / rate
    return {
        "wakes": int(late.size),
        "within_period": float(np.mean(late <= period)),
        "late_median": float(np.median(late)),
        "late_p99": float(np.percentile(late, 99)),
        "late_p999": float(np.percentile(late, 99.9)),
        "late_max": float(np.max(late)),
    }


def _measure(rate: float, seconds: float, priority: int, cpu: int) -> dict[str, float]:
    return summary(wake_lateness(rate, seconds, priority, cpu), rate)


def timer_floor(rate: float, seconds: float, priority: int = 0) -> dict[str, Any]:
    """Every CPU's wake lateness at once (one process each), and the worst CPU's share."""
    cpus = sorted(os.sched_getaffinity(0))
    # spawn: a fresh interpreter per CPU, nothing inherited that could wake it
    with multiprocessing.get_context("spawn").Pool(len(cpus)) as pool:
        results = pool.starmap(_measure, [(rate, seconds, priority, cpu) for cpu in cpus])
    per_cpu = dict(zip(cpus, results, strict=True))
    return {
        "rate": rate,
        "seconds": seconds,
        "realtime_priority": priority,
        "cpus": {str(cpu): figures for cpu, figures in per_cpu.items()},
        "within_period": min(figures["within_period"] for figures in results),
    }


def main() -> int:
    """Measure the floor and print it (or one JSON object)."""
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--rate", type=float, default=1000.0, help="wakes per second (Hz)")
    parser.add_argument("--seconds", type=float, default=10.0, help="how long, s")
    parser.add_argument(
        "--realtime-priority", type=int, default=0, help="SCHED_FIFO priority (0: default)"
    )
    parser.add_argument(
        "--json",
        action="store_true",
        help="print one JSON object instead, and write no results (for another bench)",
    )
    args = parser.parse_args()
    if not (args.rate > 0.0 and args.seconds > 0.0) or not 0 <= args.realtime_priority <= 99:
        parser.error("--rate and --seconds must be > 0, --realtime-priority 0-99")
    try:
        floor = timer_floor(args.rate, args.seconds, args.realtime_priority)
    except PermissionError:
        sys.exit(
            f"SCHED_FIFO {args.realtime_priority} refused: it needs CAP_SYS_NICE or an rtprio "
            "limit (README, 'On the wall clock')"
        )
    if args.json:
        print(json.dumps(floor))
        return 0
    scheduler = f"FIFO {args.realtime_priority}" if args.realtime_priority else "default"
    print(f"bare timer, {args.rate:g} Hz, {scheduler} scheduler, {args.seconds:g} s per CPU:")
    for cpu, f in floor["cpus"].items():
        print(
            f"  CPU {cpu}: {f['within_period']:.3%} of wakes within one period, late median "
            f"{f['late_median'] * 1e3:.3f} ms, p99 {f['late_p99'] * 1e3:.3f} ms, p99.9 "
            f"{f['late_p999'] * 1e3:.3f} ms, max {f['late_max'] * 1e3:.2f} ms"
        )
    print(f"  worst CPU: {floor['within_period']:.3%} within one period")
    figures = [Figure("worst CPU: wakes within one period", floor["within_period"], "1")]
    for cpu, f in floor["cpus"].items():
        figures += [
            Figure(f"CPU {cpu}: wakes within one period", f["within_period"], "1"),
            Figure(f"CPU {cpu}: late median", f["late_median"], "s"),
            Figure(f"CPU {cpu}: late p99", f["late_p99"], "s"),
            Figure(f"CPU {cpu}: late p99.9", f["late_p999"], "s"),
            Figure(f"CPU {cpu}: late max", f["late_max"], "s"),
        ]
    write_results(
        "timer_floor",
        figures,
        details=floor,
        note=(
            f"The machine's own floor ({args.rate:g} Hz, {scheduler} scheduler, "
            f"{args.seconds:g} s per CPU): no loop on it can keep time better."
        ),
    )
    return 0


if __name__ == "__main__":
    sys.exit(main())
