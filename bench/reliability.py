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

A benchmark: it prints figures and never fails on them (the system test
``test/system/test_reliability.py`` runs the same experiments with fewer trials and asserts
the properties).
"""

from __future__ import annotations

import argparse
import sys
import tempfile
from pathlib import Path

import numpy as np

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


def main(argv: list[str] | None = None) -> int:
    """Run the experiments and print their figures."""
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
    args = parser.parse_args(argv)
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
        if "kill" in args.only:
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
        if "reboot" in args.only:
            for backend in args.reboot_over:
                r = reboot_trials(workdir, backend, args.reboots)
                print(
                    f"device reboot over {backend}: {len(r.resume)} of "
                    f"{len(r.resume) + r.failed} resumed; ready -> loop applying voltage: "
                    f"{_distribution(r.resume)}",
                    flush=True,
                )
                _print_failures(r.failures)
    return 0


if __name__ == "__main__":
    sys.exit(main())
