"""Benchmark of the closed loop: lockstep speed, realtime timing, next to a bare ping-pong.

Runs plant_sim + reference_generator + pbsmc_controller as separate processes over DDS (own
ROS_DOMAIN_ID, localhost only), first in lockstep, then in realtime at 1 kHz, and a bare
two-process rclpy ping-pong in the same run, and prints:

- lockstep: steps per second (target >= 1500 on a 2-core machine), with the default
  ``clock_period`` (/clock every 10 ms of sim time) and with /clock on every sample;
- realtime: achieved sample rate, share of commands back within one sample period
  (target >= 99 %), sensor-to-command latency median and p99, and their ratio to the
  ping-pong's round trip (target <= 1.5); once with the default scheduler and once with
  ``realtime_priority:=50`` (SCHED_FIFO) on the plant and the controller.

Usage (after ``source env.sh``): ``python bench/loop_bench.py [--seconds 10] [--json]``.
A benchmark, not a test: it prints figures and never fails on them.
"""

from __future__ import annotations

import argparse
import json
import os
import subprocess
import sys
import tempfile
import time
from pathlib import Path

from dea_controller.experiments.processes import NodeProcess

HERE = Path(__file__).resolve().parent


def run_loop(
    mode: str,
    seconds: float,
    workdir: Path,
    domain: int,
    reference_rate: float | None = None,
    plant_params: dict[str, float] | None = None,
    realtime_priority: int = 0,
) -> dict[str, float]:
    """Run the PBSMC loop in ``mode`` for ``seconds`` of wall time; return the plant's stats."""
    env = {
        "ROS_DOMAIN_ID": str(domain),
        "ROS_AUTOMATIC_DISCOVERY_RANGE": "LOCALHOST",
    }
    sim = mode == "lockstep"
    stats = workdir / f"{mode}.json"
    nodes = [
        NodeProcess(
            "dea_plant_sim",
            "plant_sim",
            {
                "mode": mode,
                "sample_rate": 1000.0,
                "stats_file": str(stats),
                "realtime_priority": realtime_priority,
                **(plant_params or {}),
            },
            log_path=workdir / f"{mode}_plant.log",
            env=env,
        ),
        NodeProcess(
            "dea_controller",
            "reference_generator",
            {
                "use_sim_time": sim,
                "frequency": 1.0,
                **({"publish_rate": reference_rate} if reference_rate else {}),
            },
            log_path=workdir / f"{mode}_reference.log",
            env=env,
        ),
        NodeProcess(
            "dea_controller",
            "pbsmc_controller",
            {"use_sim_time": sim, "realtime_priority": realtime_priority},
            log_path=workdir / f"{mode}_controller.log",
            env=env,
        ),
    ]
    try:
        time.sleep(seconds)  # a benchmark runs for a fixed wall time; nothing to wait on
    finally:
        for node in nodes:
            node.stop()
    if not stats.exists():
        sys.exit(f"{mode}: the plant wrote no statistics; see {workdir}")
    result: dict[str, float] = json.loads(stats.read_text(encoding="utf-8"))
    return result


def ping_pong(count: int, domain: int) -> dict[str, float]:
    """The bare two-process rclpy round trip."""
    env = {**os.environ, "ROS_DOMAIN_ID": str(domain), "ROS_AUTOMATIC_DISCOVERY_RANGE": "LOCALHOST"}
    script = str(HERE / "ping_pong.py")
    echo = subprocess.Popen([sys.executable, script, "echo", "60"], env=env)
    try:
        out = subprocess.run(
            [sys.executable, script, "ping", str(count)],
            env=env,
            check=True,
            capture_output=True,
            text=True,
            timeout=90,
        ).stdout
    finally:
        echo.terminate()
        echo.wait()
    result: dict[str, float] = json.loads(out.strip().splitlines()[-1])
    return result


def main() -> int:
    """Run the three measurements and print them."""
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--seconds", type=float, default=10.0, help="wall time per loop run")
    parser.add_argument("--pings", type=int, default=5000, help="round trips of the ping-pong")
    parser.add_argument("--json", action="store_true", help="print one JSON object instead")
    parser.add_argument("--reference-rate", type=float, default=None, help="publish_rate override")
    args = parser.parse_args()
    domain = 100 + os.getpid() % 100
    with tempfile.TemporaryDirectory(prefix="dea_bench_") as tmp:
        workdir = Path(tmp)
        lockstep = run_loop("lockstep", args.seconds, workdir, domain, args.reference_rate)
        clock_each_sample = run_loop(
            "lockstep", args.seconds, workdir, domain, args.reference_rate, {"clock_period": 0.0}
        )
        realtime = run_loop("realtime", args.seconds, workdir, domain, args.reference_rate)
        realtime_fifo = run_loop(
            "realtime", args.seconds, workdir, domain, args.reference_rate, realtime_priority=50
        )
        bare = ping_pong(args.pings, domain)
    ratio = realtime["latency_median"] / bare["rtt_median"]
    result = {
        "lockstep": lockstep,
        "lockstep_clock_each_sample": clock_each_sample,
        "realtime": realtime,
        "realtime_sched_fifo_50": realtime_fifo,
        "ping_pong": bare,
        "latency_ratio": ratio,
    }
    if args.json:
        print(json.dumps(result, indent=2))
        return 0
    print(
        f"lockstep : {lockstep['sample_rate']:8.0f} steps/s (target >= 1500); with /clock on "
        f"every sample instead of every 10 ms: {clock_each_sample['sample_rate']:.0f} steps/s"
    )
    for label, r in (("realtime ", realtime), ("  + FIFO ", realtime_fifo)):
        print(
            f"{label}: {r['sample_rate']:8.1f} samples/s, {r['within_period']:.2%} of commands "
            f"within one period (target >= 99 %); latency median "
            f"{r['latency_median'] * 1e3:.3f} ms, p99 {r['latency_p99'] * 1e3:.3f} ms"
        )
    print(
        f"ping-pong: median {bare['rtt_median'] * 1e3:.3f} ms, p99 {bare['rtt_p99'] * 1e3:.3f} ms "
        f"(bare rclpy round trip, {bare['rate']:.0f} round trips/s)"
    )
    print(f"ratio    : loop latency / ping-pong round trip = {ratio:.2f} (target <= 1.5)")
    return 0


if __name__ == "__main__":
    sys.exit(main())
