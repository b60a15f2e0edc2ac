"""Reliability of the rig's safety, measured at the device: hostile commands, fuzz, kills, reboots.

Every figure is taken where it matters, at the device: a wire tap
(:mod:`rigkit.wire_tap`) sits between ``hardware_driver`` and ``device_emulator`` (each its
own process, talking the real wire protocol over loopback UDP or a pseudo-terminal), forwards
every frame and records it with its arrival time. The experiments (:mod:`rigkit.reliability`,
run here with many trials):

- ``hostile``: >= 10,000 voltage commands published over DDS to a running driver (NaN, +-inf,
  negative, huge, tiny, denormal, 0 <-> 4 kV steps, 10x bursts, stale, future and unknown
  stamps); counted at the tap: frames above the ceiling, and steps faster than the slew limit.
- ``fuzz``: >= 10,000 frames injected into the driver (as if from the device) and into the
  device (as if from the driver), over UDP and serial: random bytes, genuine frames with bytes
  changed and a bad checksum, the same with the checksum made valid again (extreme fields),
  and genuine frames replayed; counted: crashes, and what each end dropped by reason.
- ``kill``: kill -9 of the controller and of the driver mid-run, N trials each; at the device,
  the time from the kill to 0 V (the driver's command frame at 0 V as the tap passes it to
  the device; for the driver, the instant the device's own watchdog drove 0 V, as the
  emulator prints it on the machine's monotonic clock), and the share within
  ``command_timeout`` + one sample.
- ``reboot``: the device killed and started again under a running loop, N trials, over UDP and
  serial: the time from the new device's first word to the loop applying voltage again.

Usage (after ``source env.sh``)::

    python bench/reliability.py [--trials 100] [--commands 10000] [--frames 10000]
                                [--reboots 20] [--only hostile fuzz kill reboot]
                                [--floor-seconds 5]

The figures go to ``bench/results/reliability.json`` and ``.md``; the time to 0 V and the time
to resume are written beside the machine's bare timer (``bench/timer_floor.py``, 1 kHz, the
trials' scheduler), measured just before the trials.

A benchmark: it prints figures and never fails on them (the system test
``test/system/test_reliability.py`` runs the same experiments with fewer trials and asserts
the properties).
"""

from __future__ import annotations

import argparse
import math
import sys
import tempfile
from pathlib import Path
from typing import Any

import numpy as np

from bench_results import Figure, Floor, bare_timer, bare_timer_floor, write_results
from rigkit.reliability import (
    CEILING_CODE,
    DRIVER,
    SAFETY,
    fuzz,
    hostile,
    kill_trials,
    reboot_trials,
)

# -- report -------------------------------------------------------------------------------------

NO_TRIAL = "no trial measured"


def _distribution(values: list[float]) -> str:
    if not values:
        return "no values"
    a = np.asarray(values) * 1e3
    return (
        f"min {a.min():.1f} ms, median {np.median(a):.1f} ms, p99 {np.percentile(a, 99):.1f} ms,"
        f" max {a.max():.1f} ms"
    )


def _print_failures(failures: list[str]) -> None:
    for k, why in enumerate(failures, start=1):
        print(f"  failed trial {k}: {why}", file=sys.stderr, flush=True)


def _timer_late(timer: dict[str, Any], stat: str, label: str) -> Floor | None:
    """The bare timer's worst CPU's lateness ``stat`` (median, p99, max), as a floor in s."""
    if "error" in timer:
        return None
    late = max(float(cpu[f"late_{stat}"]) for cpu in timer["cpus"].values())
    return Floor(f"bare timer {label}, worst CPU's wake late {stat}", late, "s")


def _times(name: str, values: list[float], timer: dict[str, Any], label: str) -> list[Figure]:
    """Median, p99 and max of ``values`` (s), each beside the bare timer's lateness."""
    a = np.asarray(values, dtype=float)
    out = []
    for stat, of in (
        ("median", np.median),
        ("p99", lambda v: np.percentile(v, 99)),
        ("max", np.max),
    ):
        value = float(of(a)) if a.size else math.nan
        out.append(Figure(f"{name} {stat}", value, "s", _timer_late(timer, stat, label), NO_TRIAL))
    return out


def main(argv: list[str] | None = None) -> int:
    """Run the experiments, print their figures and write them."""
    parser = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    parser.add_argument("--commands", type=int, default=10_000)
    parser.add_argument("--frames", type=int, default=10_000)
    parser.add_argument("--trials", type=int, default=100)
    parser.add_argument("--reboots", type=int, default=20)
    parser.add_argument(
        "--only", nargs="+", default=["hostile", "fuzz", "kill", "reboot"], help="experiments"
    )
    parser.add_argument(
        "--realtime-priority",
        type=int,
        default=0,
        help="1-99: the kill trials' driver, controller and device under SCHED_FIFO (as on a rig)",
    )
    parser.add_argument(
        "--reboot-over", nargs="+", default=["udp", "serial"], choices=["udp", "serial"]
    )
    parser.add_argument(
        "--floor-seconds",
        type=float,
        default=5.0,
        help="s of the bare timer measured before the kill and the reboot trials",
    )
    args = parser.parse_args(argv)
    figures: list[Figure] = []
    details: dict[str, Any] = {"args": vars(args)}
    with tempfile.TemporaryDirectory(prefix="reliability_") as tmp:
        workdir = Path(tmp)
        if "hostile" in args.only:
            h = hostile(workdir, args.commands)
            print(
                f"hostile: {sum(h.published.values())} commands ({len(h.published)} kinds) -> "
                f"{h.check.frames} frames at the device: {h.check.above_ceiling} above the "
                f"ceiling (code {CEILING_CODE}), {h.check.too_fast} faster than "
                f"{SAFETY.slew_rate:g} V/s (steepest {h.check.worst_rate:.3g} V/s); driver "
                f"{'running' if h.driver_alive else 'DEAD'}; counted: {h.dropped}",
                flush=True,
            )
            at_device = Floor("frames at the device", h.check.frames, "frames")
            figures += [
                Figure(
                    "hostile: frames above the ceiling", h.check.above_ceiling, "frames", at_device
                ),
                Figure(
                    "hostile: steps faster than the slew limit",
                    h.check.too_fast,
                    "frames",
                    at_device,
                ),
                Figure("hostile: steepest step", h.check.worst_rate, "V/s"),
                Figure("hostile: driver still running", int(h.driver_alive), "1"),
            ]
            details["hostile"] = {"published": h.published, "dropped": h.dropped}
        if "fuzz" in args.only:
            for target in ("driver", "device"):
                for backend in ("udp", "serial"):
                    f = fuzz(workdir, target, backend, args.frames)
                    print(
                        f"fuzz {target} over {backend}: {f.injected} frames, "
                        f"{'no crash' if f.alive else 'CRASHED'}, loop "
                        f"{'still running' if f.still_working else 'STOPPED'}; dropped by "
                        f"reason: {f.dropped} (total {sum(f.dropped.values())})",
                        flush=True,
                    )
                    run = f"fuzz {target} over {backend}"
                    figures += [
                        Figure(
                            f"{run}: dropped and counted",
                            sum(f.dropped.values()),
                            "frames",
                            Floor("frames injected", f.injected, "frames"),
                        ),
                        Figure(f"{run}: both ends running", int(f.alive), "1"),
                        Figure(f"{run}: loop still running", int(f.still_working), "1"),
                    ]
                    details[run] = {"dropped": f.dropped, "kernel_dropped": f.kernel_dropped}
        if "kill" in args.only:
            timer = bare_timer(1000.0, args.floor_seconds, args.realtime_priority)
            details["kill bare timer"] = timer
            for victim in ("pbsmc_controller", DRIVER):
                k = kill_trials(workdir, victim, args.trials, args.realtime_priority)
                fifo = f", SCHED_FIFO {args.realtime_priority}" if args.realtime_priority else ""
                print(
                    f"kill -9 {victim}{fifo}: {len(k.delays)} trials measured ({k.failed} failed): "
                    f"{k.share_within:.1%} at 0 V within {k.bound * 1e3:g} ms; "
                    f"{_distribution(k.delays)}",
                    flush=True,
                )
                causes = ", ".join(f"{n} by the {c}" for c, n in sorted(k.causes.items()))
                print(f"  0 V at the device: {causes or 'never'}", flush=True)
                for delay, how in k.late:
                    print(f"  past {k.bound * 1e3:g} ms: {delay * 1e3:.1f} ms, by the {how}")
                for reason, count in k.skip_reasons.items():
                    print(f"  {count} trial(s) made again: {reason}", flush=True)
                _print_failures(k.failures)
                run = f"kill -9 {victim}{fifo}"
                figures.append(
                    Figure(
                        f"{run}: share at 0 V within {k.bound * 1e3:g} ms",
                        k.share_within,
                        "1",
                        bare_timer_floor(timer, "before the kill trials"),
                        NO_TRIAL,
                    )
                )
                figures += _times(f"{run}: time to 0 V", k.delays, timer, "before the kill trials")
                figures.append(Figure(f"{run}: failed trials", k.failed, "trials"))
                details[run] = {
                    "measured": k.measured,
                    "causes": k.causes,
                    "skip_reasons": k.skip_reasons,
                    "failures": k.failures,
                }
        if "reboot" in args.only:
            timer = bare_timer(1000.0, args.floor_seconds)
            details["reboot bare timer"] = timer
            for backend in args.reboot_over:
                r = reboot_trials(workdir, backend, args.reboots)
                print(
                    f"device reboot over {backend}: {len(r.resume)} of "
                    f"{len(r.resume) + r.failed} resumed; ready -> loop applying voltage: "
                    f"{_distribution(r.resume)}",
                    flush=True,
                )
                _print_failures(r.failures)
                run = f"device reboot over {backend}"
                figures.append(
                    Figure(
                        f"{run}: resumed",
                        len(r.resume),
                        "trials",
                        Floor("reboots", len(r.resume) + r.failed, "trials"),
                    )
                )
                figures += _times(
                    f"{run}: ready -> loop applying voltage",
                    r.resume,
                    timer,
                    "before the reboot trials",
                )
                details[run] = {"resume": r.resume, "failures": r.failures}
    write_results(
        "reliability",
        figures,
        details=details,
        note=(
            "Measured at the device (a wire tap, or the emulator's own account of its output). "
            "Counts stand beside what was sent; times beside the bare timer (1 kHz)."
        ),
    )
    return 0


if __name__ == "__main__":
    sys.exit(main())
