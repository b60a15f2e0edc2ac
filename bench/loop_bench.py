"""Benchmark of the closed loop against the bare rclpy ping-pong, both measured in this run.

The loop is plant_sim + reference_generator + pbsmc_controller as separate processes over DDS
(own ROS_DOMAIN_ID, localhost only), with the ``recorder`` beside it where a lab would record.
The floors are the machine's own (``timer_floor.py``: a process per CPU that only wakes on
the loop's schedule, measured just before each wall-clock case, since this machine's timekeeping
changes from minute to minute) and two-process ping-pongs (``ping_pong.py``) with the loop's
messages, QoS and scheduling: paced like the plant (one ping per sample period, whatever came
back) for the wall-clock loop, one at a time for lockstep (the ceiling of its steps per second).
Each ping-pong is measured on the stock path (``SingleThreadedExecutor``) and on the loop's own
(``EventsExecutor``, the nodes' default ``executor``), and every loop figure is printed with its
ratio to both, and each on-time share against the bare timer's. The targets are those of
issue 13; the figures are shares and ratios of the same run, never a pass or a failure.
Each figure is written beside its floor to ``bench/results/loop_bench.json`` and ``.md``.

Cases: lockstep (the default ``clock_period``, and /clock on every sample); realtime with the
recorder at 1 kHz (default scheduler, then ``realtime_priority:=50``) and at 2 kHz (FIFO); then
the same under load: a CPU hog, and a second loop on another domain. A histogram of the
sensor-to-command latency against the ping-pongs' round trips goes to ``--figure`` (PNG).

Usage (after ``source env.sh``): ``python bench/loop_bench.py [--seconds 8] [--quick] [--json]``.
"""

from __future__ import annotations

import argparse
import json
import os
import subprocess
import sys
import tempfile
from collections.abc import Iterator, Mapping
from contextlib import ExitStack, contextmanager
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

from bench_results import Figure, Floor, bare_timer, bare_timer_floor, write_results
from dea_controller.experiments.processes import NodeProcess, realtime_environment
from dea_interfaces.loop_timing import HISTOGRAM_BIN

HERE = Path(__file__).resolve().parent
FIFO = 50  # the SCHED_FIFO priority of the "+ FIFO" cases
START_TIMEOUT = 60.0  # s a case may take to start and finish beyond its duration


@dataclass(frozen=True)
class Case:
    """One loop run: mode, rate, scheduler, recorder, load."""

    label: str
    mode: str = "realtime"
    rate: float = 1000.0
    priority: int = 0
    recorder: bool = True
    load: str = ""  # "", "hog" (a busy process) or "loop" (a second loop, another domain)
    plant: Mapping[str, object] = field(default_factory=dict)


def domain_env(domain: int) -> dict[str, str]:
    """The environment of a run on its own domain, localhost only."""
    return {"ROS_DOMAIN_ID": str(domain), "ROS_AUTOMATIC_DISCOVERY_RANGE": "LOCALHOST"}


@contextmanager
def loop_nodes(
    case: Case, seconds: float, workdir: Path, domain: int, tag: str
) -> Iterator[tuple[NodeProcess, Path]]:
    """The loop's processes for ``case``; yields the plant and its stats file, stops the rest."""
    sim = case.mode == "lockstep"
    env = {**domain_env(domain), **realtime_environment(0 if sim else case.priority)}
    stats = workdir / f"{tag}.json"
    readers = 2 if case.recorder else 1
    with ExitStack() as stack:
        nodes = []
        if case.recorder:
            nodes.append(
                NodeProcess(
                    "dea_controller",
                    "recorder",
                    {"output": str(workdir / f"{tag}_bag"), "use_sim_time": sim},
                    log_path=workdir / f"{tag}_recorder.log",
                    env=env,
                )
            )
        nodes.append(
            NodeProcess(
                "dea_controller",
                "reference_generator",
                {"use_sim_time": sim, "frequency": 1.0},
                log_path=workdir / f"{tag}_reference.log",
                env=env,
            )
        )
        nodes.append(
            NodeProcess(
                "dea_controller",
                "pbsmc_controller",
                {"use_sim_time": sim, "realtime_priority": case.priority},
                log_path=workdir / f"{tag}_controller.log",
                env=env,
            )
        )
        plant = NodeProcess(
            "dea_plant_sim",
            "plant_sim",
            {
                "mode": case.mode,
                "sample_rate": case.rate,
                "duration": seconds,
                "wait_for_subscribers": readers,
                "stats_file": str(stats),
                "realtime_priority": case.priority,
                **case.plant,
            },
            log_path=workdir / f"{tag}_plant.log",
            env=env,
        )
        for node in (*nodes, plant):
            stack.enter_context(node)
        yield plant, stats


def run_case(case: Case, seconds: float, workdir: Path, domain: int) -> dict[str, Any]:
    """Run ``case`` for ``seconds`` of samples; the plant's statistics (and the load's)."""
    tag = case.label.replace(" ", "_").replace("/", "_")
    with ExitStack() as stack:
        second: Path | None = None
        if case.load == "hog":
            hog = subprocess.Popen([sys.executable, "-c", "while True: pass"])
            stack.callback(hog.wait)
            stack.callback(hog.kill)
        elif case.load == "loop":
            twin = Case("twin", case.mode, case.rate, case.priority, case.recorder)
            # long enough to outlast the measured loop, which starts after it
            _, second = stack.enter_context(
                loop_nodes(twin, seconds + 10.0, workdir, domain + 1, f"{tag}_twin")
            )
        plant, stats = stack.enter_context(loop_nodes(case, seconds, workdir, domain, tag))
        try:
            plant.wait(seconds + START_TIMEOUT)
        except subprocess.TimeoutExpired:
            sys.exit(f"{case.label}: the plant did not finish; see {workdir}")
    if not stats.exists():
        sys.exit(f"{case.label}: the plant wrote no statistics; see {workdir}")
    result: dict[str, Any] = json.loads(stats.read_text(encoding="utf-8"))
    if second is not None and second.exists():
        result["second_loop"] = json.loads(second.read_text(encoding="utf-8"))
    return result


def ping_pong(
    domain: int, executor: str, count: int, rate: float = 0.0, priority: int = 0
) -> dict[str, Any]:
    """The bare two-process round trip on ``executor``: paced at ``rate``, or one at a time."""
    # the path the loop takes: asynchronous publication when paced under FIFO, as the sweep
    env = {**os.environ, **domain_env(domain), **realtime_environment(priority if rate else 0)}
    script = str(HERE / "ping_pong.py")
    common = ["--executor", executor, "--realtime-priority", str(priority)]
    echo = subprocess.Popen(
        [sys.executable, script, "echo", "--seconds", "120", *common],
        env=env,
        stderr=subprocess.DEVNULL,  # its log lines; the ping reports what went wrong
    )
    try:
        out = subprocess.run(
            [
                sys.executable,
                script,
                "ping",
                # this bench's results hold the round trips: the ping writes none of its own
                *("--count", str(count), "--rate", str(rate), "--no-results"),
                *common,
            ],
            env=env,
            check=True,
            capture_output=True,
            text=True,
            timeout=120,
        ).stdout
    finally:
        echo.terminate()
        echo.wait()
    result: dict[str, Any] = json.loads(out.strip().splitlines()[-1])
    return result


def ratio(a: float, b: float) -> float:
    """``a / b`` of two figures (NaN if ``b`` is 0)."""
    return a / b if b else float("nan")


def ms(value: float) -> str:
    """A time in s, printed in ms."""
    return f"{value * 1e3:.3f} ms"


def target(ok: bool) -> str:
    """How a figure stands against its target."""
    return "met" if ok else "NOT met"


def loop_figures(
    cases: list[Case],
    runs: Mapping[str, Mapping[str, Any]],
    floors: Mapping[str, Mapping[str, Any]],
    timers: Mapping[str, Mapping[str, Any]],
) -> list[Figure]:
    """Each case's figures, each beside its floor from this run.

    Lockstep: steps per second against the one-at-a-time ping-pong's round trips per second (the
    ceiling of a lockstep step). Wall clock: the share of samples answered within one period
    against the bare timer measured just before the unloaded case of the same rate and
    scheduler, and the latency against the ping-pong on the loop's executor at that rate.
    """
    ceiling = floors["events lockstep"]
    # the unloaded case of each rate and scheduler, before which the bare timer was measured
    timed_before = {(c.rate, c.priority): c.label for c in cases if c.label in timers}
    figures = []
    for case in cases:
        r = runs[case.label]
        if case.mode == "lockstep":
            figures.append(
                Figure(
                    f"{case.label}: steps per second",
                    float(r["sample_rate"]),
                    "1/s",
                    Floor("events ping-pong, one at a time: round trips/s", ceiling["rate"], "1/s"),
                )
            )
            continue
        timed = timed_before[(case.rate, case.priority)]
        figures.append(
            Figure(
                f"{case.label}: samples answered within one period",
                float(r["within_period"]),
                "1",
                bare_timer_floor(timers[timed], f"before '{timed}'"),
            )
        )
        if "second_loop" in r:
            figures.append(
                Figure(
                    f"{case.label}: the second loop within one period",
                    float(r["second_loop"]["within_period"]),
                    "1",
                    bare_timer_floor(timers[timed], f"before '{timed}'"),
                )
            )
        key = f"events {case.rate / 1000:g} kHz p{case.priority}"
        pong = floors.get(key)
        for stat, quantile in (("median", "median"), ("p99", "p99"), ("p999", "p99.9")):
            floor = None
            if pong is not None:
                floor = Floor(f"{key} ping-pong, round trip {quantile}", pong[f"rtt_{stat}"], "s")
            figures.append(
                Figure(f"{case.label}: latency {quantile}", float(r[f"latency_{stat}"]), "s", floor)
            )
    return figures


def plot_histograms(path: Path, curves: Mapping[str, list[int]]) -> None:
    """Latency histograms (each normalised to its count), log scale, on one figure."""
    import numpy as np
    from matplotlib.figure import Figure  # the object API: no pyplot state, no display

    fig = Figure(figsize=(8, 4.5))
    ax = fig.subplots()
    for label, counts in curves.items():
        c = np.asarray(counts, dtype=float)
        if c.sum() == 0:
            continue
        edges = np.arange(c.size + 1) * HISTOGRAM_BIN * 1e3
        ax.stairs(c / c.sum(), edges, label=label)
    ax.set_yscale("log")
    ax.set_xlim(0.0, 3.0)
    ax.axvline(1.0, color="k", lw=0.8, ls=":")
    ax.set_xlabel("sample sent -> its command received (ms); ping -> pong for the floors")
    ax.set_ylabel(f"share per {HISTOGRAM_BIN * 1e6:.0f} us bin")
    ax.set_title("1 kHz loop with the recorder against the bare ping-pong")
    ax.legend(fontsize=8)
    fig.tight_layout()
    fig.savefig(path, dpi=120)


def main() -> int:
    """Run the floors and the loop cases and print them against the targets."""
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--seconds", type=float, default=8.0, help="samples per loop case, s")
    parser.add_argument("--quick", action="store_true", help="no load cases")
    parser.add_argument("--json", action="store_true", help="print one JSON object instead")
    parser.add_argument(
        "--figure", type=Path, default=Path("bench/results/loop_latency.png"), help="histogram PNG"
    )
    args = parser.parse_args()
    domain = 100 + os.getpid() % 90
    pings = round(args.seconds * 1000)
    floors: dict[str, dict[str, Any]] = {}
    for executor in ("single_threaded", "events"):
        floors[f"{executor} lockstep"] = ping_pong(domain, executor, pings)
        for priority in (0, FIFO):
            floors[f"{executor} 1 kHz p{priority}"] = ping_pong(
                domain, executor, pings, 1000.0, priority
            )
    floors["events 2 kHz p50"] = ping_pong(domain, "events", 2 * pings, 2000.0, FIFO)
    cases = [
        Case("lockstep", "lockstep", recorder=False),
        Case("lockstep clock each sample", "lockstep", recorder=False, plant={"clock_period": 0.0}),
        Case("lockstep + recorder", "lockstep"),
        Case("1 kHz + recorder"),
        Case("1 kHz + recorder + FIFO", priority=FIFO),
        Case("2 kHz + recorder + FIFO", rate=2000.0, priority=FIFO),
    ]
    if not args.quick:
        cases += [
            Case("lockstep + hog", "lockstep", recorder=False, load="hog"),
            Case("1 kHz + recorder + hog", load="hog"),
            Case("1 kHz + recorder + FIFO + hog", priority=FIFO, load="hog"),
            Case("1 kHz + recorder + FIFO + 2nd loop", priority=FIFO, load="loop"),
        ]
    runs: dict[str, dict[str, Any]] = {}
    timers: dict[str, dict[str, Any]] = {}  # the bare timer just before each case
    with tempfile.TemporaryDirectory(prefix="dea_bench_") as tmp:
        for case in cases:
            if case.mode == "realtime" and not case.load:
                timers[case.label] = bare_timer(case.rate, args.seconds, case.priority)
            runs[case.label] = run_case(case, args.seconds, Path(tmp), domain)
    record = {"floors": floors, "timers": timers, "loops": runs}
    write_results(
        "loop_bench",
        loop_figures(cases, runs, floors, timers),
        details=record,
        note=(
            "Floors of the same run: the bare timer (bench/timer_floor.py) just before each "
            "unloaded wall-clock case, the two-process ping-pong (bench/ping_pong.py)."
        ),
    )
    if args.json:
        print(json.dumps(record, indent=2))
        return 0

    print("floors (bare two-process ping-pong, this run):")
    for label, f in floors.items():
        paced = f"{float(f['within_period']):.2%} within one period, " if f["rate_asked"] else ""
        print(
            f"  {label:24s}: {paced}median {ms(f['rtt_median'])}, p99 {ms(f['rtt_p99'])}, "
            f"p99.9 {ms(f['rtt_p999'])}, {float(f['rate']):.0f} round trips/s"
        )
    print("loop (plant's view: sample sent -> command received):")
    for label, r in runs.items():
        extra = ""
        if "second_loop" in r:
            s = r["second_loop"]
            extra = f"; the second loop: {float(s['within_period']):.2%}"
        print(
            f"  {label:36s}: {float(r['sample_rate']):7.0f} samples/s, "
            f"{float(r['within_period']):.2%} within one period, median "
            f"{ms(r['latency_median'])}, p99 {ms(r['latency_p99'])}, p99.9 "
            f"{ms(r['latency_p999'])}{extra}"
        )

    print("targets (issue 13):")
    for label, share_target, floor_key in (
        ("1 kHz + recorder + FIFO", 0.999, "1 kHz p50"),
        ("1 kHz + recorder", 0.99, "1 kHz p0"),
        ("2 kHz + recorder + FIFO", 0.99, None),
    ):
        r = runs[label]
        share = float(r["within_period"])
        met = target(share >= share_target)
        print(f"  {label}: {share:.2%} within one period (>= {share_target:.1%}: {met})")
        timer = timers[label]
        if "error" in timer:
            print(f"    the machine's bare timer: not measured: {timer['error']}")
        else:
            floor = float(timer["within_period"])
            verdict = (
                "the target is above this machine's own floor"
                if floor < share_target
                else "the floor allows the target"
            )
            print(
                f"    the machine's bare timer just before: {floor:.2%} of wakes within one "
                f"period (worst CPU; x{ratio(share, floor):.3f} of it): {verdict}"
            )
        if floor_key is None:
            continue
        for executor in ("single_threaded", "events"):
            f = floors[f"{executor} {floor_key}"]
            p99 = ratio(r["latency_p99"], f["rtt_p99"])
            med = ratio(r["latency_median"], f["rtt_median"])
            print(
                f"    against the {executor} ping-pong: p99 x{p99:.2f} (<= 1.2: "
                f"{target(p99 <= 1.2)}), median x{med:.2f} (<= 1.1: {target(med <= 1.1)})"
            )
    steps = float(runs["lockstep"]["sample_rate"])
    print(f"  lockstep: {steps:.0f} steps/s (>= 2500: {target(steps >= 2500)})", end="")
    for executor in ("single_threaded", "events"):
        ceiling = float(floors[f"{executor} lockstep"]["rate"])
        print(f"; {ratio(steps, ceiling):.2f} of the {executor} ping-pong's rate", end="")
    print()
    if not args.quick:
        print("under load (how far each falls):")
        for loaded, base in (
            ("lockstep + hog", "lockstep"),
            ("1 kHz + recorder + hog", "1 kHz + recorder"),
            ("1 kHz + recorder + FIFO + hog", "1 kHz + recorder + FIFO"),
            ("1 kHz + recorder + FIFO + 2nd loop", "1 kHz + recorder + FIFO"),
        ):
            key = "sample_rate" if base == "lockstep" else "within_period"
            a, b = float(runs[loaded][key]), float(runs[base][key])
            unit = "{:.0f} steps/s" if key == "sample_rate" else "{:.2%}"
            print(
                f"  {loaded}: {unit.format(a)} against {unit.format(b)} unloaded "
                f"(x{ratio(a, b):.3f})"
            )
    curves = {
        "loop 1 kHz + recorder + FIFO": runs["1 kHz + recorder + FIFO"]["latency_histogram"],
        "loop 1 kHz + recorder": runs["1 kHz + recorder"]["latency_histogram"],
        "ping-pong events FIFO": floors["events 1 kHz p50"]["latency_histogram"],
        "ping-pong single_threaded FIFO": floors["single_threaded 1 kHz p50"]["latency_histogram"],
        "ping-pong single_threaded": floors["single_threaded 1 kHz p0"]["latency_histogram"],
    }
    args.figure.parent.mkdir(parents=True, exist_ok=True)
    plot_histograms(args.figure, curves)
    print(f"histogram: {args.figure}")
    return 0


if __name__ == "__main__":
    sys.exit(main())
