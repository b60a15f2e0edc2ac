"""``play`` at the recorded pace and unpaced, into the recorder: messages/s, and what arrived.

A lockstep run is recorded first (PBSMC, a 1 Hz sine, ``--seconds`` of it, by the sweep); it
is then played with ``play --wait-for-subscribers`` into a recorder on a domain of its own at
each rate: at ``--rate 1`` the pace is the recording's own (its messages per second of log
time), at ``--rate inf`` it is what play and DDS sustain. For each: play's own figure
(messages over the time from its first message to its last), and the messages the new bag holds
against those played, per topic (the commands are withheld, as by default).

Usage (after ``source env.sh``)::

    python bench/play_bench.py [--seconds 10] [--rates 1 inf]

A benchmark: it prints figures (and writes them to ``bench/results/``) and never fails on
them (``test/system/test_play.py`` asserts the properties).
"""

from __future__ import annotations

import argparse
import os
import re
import signal
import subprocess
import sys
import tempfile
import time
from pathlib import Path

from bench_results import Figure, Floor, write_results
from dea_controller.experiments.processes import find_executable, middleware_environment
from dea_controller.experiments.run_monitor import RunMonitor
from dea_controller.experiments.sweep_plan import RunSpec
from dea_controller.experiments.sweep_run import SweepOptions
from dea_controller.experiments.sweep_schedule import run_sweep
from dea_controller.recording.playback import COMMAND_TOPICS, bag_topics

PLAYED = re.compile(r"played (\d+) messages in ([\d.]+) s \((\d+) messages/s\)")


def play_once(
    source: Path, workdir: Path, rate: str, domain: int, pace: Floor | None = None
) -> tuple[str, list[Figure]]:
    """One play of ``source`` at ``rate`` into a fresh recorder; the line of figures, and them.

    ``pace``: the messages/s of a play at the recorded pace in this run, beside this one's.
    """
    env = {
        **os.environ,
        **middleware_environment(),
        "ROS_DOMAIN_ID": str(domain),
        "ROS_AUTOMATIC_DISCOVERY_RANGE": "LOCALHOST",
    }
    bag = workdir / f"replayed_{rate}"
    topics = bag_topics(source)
    played_topics = {t: b.count for t, b in topics.items() if t not in COMMAND_TOPICS}
    monitor = RunMonitor(domain)
    recorder = subprocess.Popen(
        [
            str(find_executable("dea_controller", "recorder")),
            *("--ros-args", "-p", f"output:={bag}"),
        ],
        stdout=subprocess.DEVNULL,
        stderr=subprocess.DEVNULL,
        env=env,
    )
    try:
        started = time.monotonic()
        played = subprocess.run(
            [
                str(find_executable("dea_controller", "play")),
                str(source),
                *("--rate", rate, "--wait-for-subscribers"),
            ],
            capture_output=True,
            text=True,
            env=env,
            check=False,
        )
        wall = time.monotonic() - started
        figures = PLAYED.search(played.stdout + played.stderr)
        status = monitor.wait_for_status(
            lambda s: all(s.messages.get(t, 0) >= n for t, n in played_topics.items()),
            timeout=30.0,
        )
        got = monitor.status.messages
    finally:
        recorder.send_signal(signal.SIGINT)
        recorder.wait(timeout=30)
        monitor.close()
    if played.returncode != 0 or figures is None:
        return f"rate {rate}: play failed ({played.returncode}): {played.stderr[-300:]}", []
    arrived = sum(min(got.get(t, 0), n) for t, n in played_topics.items())
    total = sum(played_topics.values())
    line = (
        f"rate {rate}: {figures.group(1)} messages in {figures.group(2)} s, "
        f"{figures.group(3)} messages/s (play's figure; {wall:.1f} s with start-up); "
        f"the recorder got {arrived} of {total}"
        + ("" if status is not None else " (it stopped short)")
    )
    return line, [
        Figure(f"rate {rate}: messages/s (play's figure)", int(figures.group(3)), "1/s", pace),
        Figure(f"rate {rate}: s from the first message to the last", float(figures.group(2)), "s"),
        Figure(f"rate {rate}: s with start-up", wall, "s"),
        Figure(
            f"rate {rate}: messages the recorder got",
            arrived,
            "messages",
            Floor("messages played", total, "messages"),
        ),
    ]


def main() -> int:
    """Record a run, play it at each rate, print the figures."""
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--seconds", type=float, default=10.0, help="s of the recorded run")
    parser.add_argument("--rates", nargs="+", default=["1", "inf"])
    args = parser.parse_args()
    base = (os.getpid() * 7) % 90 + 1
    with tempfile.TemporaryDirectory() as scratch:
        workdir = Path(scratch)
        (result,) = run_sweep(
            [RunSpec("pbsmc", "sine", 1.0, args.seconds)],
            workdir / "source",
            SweepOptions(),
            domain_base=base,
            out=open(os.devnull, "w"),  # noqa: SIM115 (closed with the process)
        )
        if result.error is not None:
            print(f"the source run failed: {result.error}", file=sys.stderr)
            return 1
        source = Path(result.bag)
        topics = bag_topics(source)
        count = sum(t.count for t in topics.values())
        print(f"play_bench: source bag {count} messages over {len(topics)} topics")
        figures: list[Figure] = []
        pace: Floor | None = None  # rate 1's messages/s, once measured
        for index, rate in enumerate(args.rates):
            domain = (base + 3 + index) % 100 + 1
            line, measured = play_once(source, workdir, rate, domain, pace if rate != "1" else None)
            print("  " + line)
            figures += measured
            if rate == "1" and measured:
                pace = Floor("rate 1 (the recorded pace): messages/s", measured[0].value, "1/s")
    if not figures:
        print("play_bench: every play failed; no results written", file=sys.stderr)
        return 1
    write_results(
        "play_bench",
        figures,
        details={"source_messages": count, "topics": len(topics), "rates": args.rates},
        note=(
            "At --rate 1 the pace is the recording's own by design, and the floor of the other "
            "rates; the recorder's count is read against the messages played."
        ),
    )
    return 0


if __name__ == "__main__":
    sys.exit(main())
