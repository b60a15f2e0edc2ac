"""The rig swap on the wall clock: how well PBSMC tracks through hardware_driver and the emulator.

For each backend, a device emulator (SCHED_FIFO 60) and ``sweep --plant hardware --controllers
pbsmc --frequencies 1 --realtime-priority 50 --repeat N`` against it, as the README's rig swap
runs it; the lockstep run the sweep adds (``--repeat`` 2 or more) is the floor each run's errors
are read against, and
the machine's bare 1 kHz timer (``bench/timer_floor.py``) the floor of each run's on-time share.

Prints, per run: e_m / e_rms (eq. 17, %) against lockstep's, the share of samples the driver
answered within one period, and whether the run rang; writes them to
``bench/results/rig_swap_bench.{json,md}``. ``test/system/test_hardware_driver.py`` asserts what
the swapped loop guarantees on any machine; how well it tracks is the machine's timing, measured
here.

Usage (after ``source env.sh``)::

    python bench/rig_swap_bench.py [--backends udp serial] [--repeat 3]
"""

from __future__ import annotations

import argparse
import json
import socket
import subprocess
import sys
import tempfile
from pathlib import Path
from typing import Any

from bench_results import Figure, Floor, bare_timer, bare_timer_floor, write_results
from dea_controller.experiments.processes import find_executable
from rigkit.emulator import driver_params, emulator_process

DRIVER = "hardware_driver"
FREQUENCY = 1.0  # Hz: the README's rig swap


def free_port() -> int:
    """A loopback UDP port free now, for the driver (the emulator answers only it)."""
    with socket.socket(socket.AF_INET, socket.SOCK_DGRAM) as probe:
        probe.bind(("127.0.0.1", 0))
        return int(probe.getsockname()[1])


def swap_sweep(backend: str, repeat: int, workdir: Path) -> dict[str, Any]:
    """One repeated rig-swap sweep over ``backend``; its summary.json."""
    args: list[str] = ["--realtime-priority", "60"]
    driver_port = None
    if backend == "udp":
        driver_port = free_port()
        args += ["--bind", "127.0.0.1:0", "--host", f"127.0.0.1:{driver_port}"]
    out = workdir / f"sweep_{backend}"
    with emulator_process(backend, *args) as (_, address):
        params = workdir / f"rig_{backend}.yaml"
        values = driver_params(backend, address, driver_port)
        lines = [f"    {k}: {json.dumps(v)}" for k, v in values.items()]
        params.write_text(f"{DRIVER}:\n  ros__parameters:\n" + "\n".join(lines) + "\n")
        subprocess.run(
            [
                str(find_executable("dea_controller", "sweep")),
                *("--plant", "hardware", "--controllers", "pbsmc"),
                *("--frequencies", str(FREQUENCY), "--repeat", str(repeat)),
                *("--realtime-priority", "50", "--params-file", str(params)),
                *("--output", str(out)),
            ],
            check=False,
        )
    summary: dict[str, Any] = json.loads((out / "summary.json").read_text())
    return summary


def figures_of(backend: str, summary: dict[str, Any], timer: Floor | None) -> list[Figure]:
    """Each wall-clock run's errors against the lockstep run's, and its on-time share."""
    lockstep = [r for r in summary.get("lockstep_runs", []) if r["error"] is None]
    base = lockstep[0] if lockstep else None  # (--repeat 1 runs no lockstep run)
    figures = []
    for run in summary["runs"]:
        label = f"{backend} run {run['repetition']}"
        why = run["error"] or ""
        for metric in ("e_m", "e_rms"):
            value = run[metric] if run[metric] is not None else float("nan")
            floor = None if base is None else Floor(f"lockstep {metric}", base[metric], "%")
            figures.append(Figure(f"{label} {metric}", value, "%", floor, why))
        on_time = run["on_time"] if run["on_time"] is not None else float("nan")
        figures.append(Figure(f"{label} on time", on_time, "1", timer, why or "no stats file"))
        figures.append(Figure(f"{label} rang", float(bool(run["rings"])), "1"))
    return figures


def main(argv: list[str] | None = None) -> int:
    """Run the swap over each backend; print and write the figures."""
    parser = argparse.ArgumentParser(description=__doc__.split("\n", 1)[0])
    parser.add_argument("--backends", nargs="+", choices=("udp", "serial"), default=["udp"])
    parser.add_argument(
        "--repeat",
        type=int,
        default=3,
        help="wall-clock runs per backend (2 or more: a lockstep floor)",
    )
    args = parser.parse_args(argv)
    if args.repeat < 1:
        parser.error(f"--repeat must be >= 1, got {args.repeat}")
    figures: list[Figure] = []
    with tempfile.TemporaryDirectory() as scratch:
        for backend in args.backends:
            timer = bare_timer_floor(bare_timer(1000.0, 5.0), "1 kHz")
            summary = swap_sweep(backend, args.repeat, Path(scratch))
            figures += figures_of(backend, summary, timer)
    for figure in figures:
        floor = figure.floor
        beside = "" if floor is None else f" (floor: {floor.name} {floor.value:.4g})"
        print(f"{figure.name}: {figure.value:.4g} {figure.unit}{beside}")
    write_results(
        "rig_swap_bench",
        figures,
        note="Wall-clock rig-swap runs of PBSMC at 1 Hz; floors: the sweep's lockstep run, and "
        "the bare 1 kHz timer measured just before.",
    )
    return 0


if __name__ == "__main__":
    sys.exit(main())
