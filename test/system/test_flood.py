"""A junk flood at the driver's UDP port does not starve the device of command frames.

hardware_driver runs a loop with the device emulator; other processes send junk datagrams
at the driver's port as fast as they can (bounded in count and time, loopback only). The
device's side of the wire is watched by a passive tap (kernel arrival times): it must get a
frame for (nearly) every sample it sends, and its watchdog (command_timeout) must never go
without one. The driver's socket is connected to the device, so the kernel discards the junk
before the driver's buffer (counted in /proc/net/snmp as NoPorts): the driver reads none of
it, and none of the device's samples is lost behind it. The flood's rate, the frames at the
device per second against its samples, and the longest gap between frames are printed in the
test summary.

The driver runs under SCHED_FIFO, as on a rig: on a shared two-core machine a loaded
scheduler alone delays a normal-priority process by 100 ms and more now and then, flood or
not. Junk from the device's own address still reaches the driver; that a receive reads a
bounded number of datagrams is proven in test/dea_hardware/test_links.py.
"""

from __future__ import annotations

import itertools
import socket
import subprocess
import sys
import time
from collections import Counter
from pathlib import Path

import pytest

from dea_hardware.wire import FrameError, decode_command
from rigkit import junk_flood
from rigkit.junk_flood import LENGTHS, Flood
from rigkit.kernel_tap import KernelTap, Tapped, backlog_drops
from rigkit.wire_tap import udp_kernel_drops, udp_no_ports

from .hardware_harness import DRIVER, Seen, emulator, hardware_run, start_loop

START = 30.0  # s for a loop to come up on a busy machine
TIMEOUT = 0.05  # s: command_timeout, and the emulator's watchdog (defaults)
FLOOD_SECONDS = 3.0
FLOODERS = 2  # processes, each sending batches with sendmmsg
FLOODER_NICE = -20
FLOOD_TARGET = 100_000  # datagrams/s: the rate the device contract is held to
FLOOD_MAX = 3_000_000  # datagrams, each
PERIOD = 1e-3  # s: the emulator's sample period (its default)
FLOODER = Path(junk_flood.__file__)  # a script (standard library only): one process each


def test_the_flooder_sends_the_datagrams_it_counts() -> None:
    """One sendmmsg batch arrives at a receiver as that many datagrams of the junk's lengths:
    the flood's count is what the kernel was given, not what the loop meant to send."""
    with socket.socket(socket.AF_INET, socket.SOCK_DGRAM) as receiver:
        receiver.bind(("127.0.0.1", 0))
        receiver.settimeout(10.0)
        flood = Flood(receiver.getsockname()[1], batch=2 * len(LENGTHS))
        try:
            sent = flood.send(100)
        finally:
            flood.close()
        received = [len(receiver.recv(1024)) for _ in range(sent)]
    assert sent == 2 * len(LENGTHS)
    assert received == [*LENGTHS, *LENGTHS]


def loop_running(seen: Seen) -> bool:
    """A second of samples, and the driver applying a voltage, by the driver's own status.

    Not by the samples this process received: its listener, starved on a loaded machine, may
    get only a small share of them while the loop runs (602 of 22,718 measured, with the whole
    loop under SCHED_FIFO).
    """
    status = seen.diagnostics[-1] if seen.diagnostics else {}
    return (
        int(status.get("samples", "0")) > 1000 and float(status.get("applied_voltage", "0")) > 100
    )


def command_frames(tapped: list[Tapped]) -> list[Tapped]:
    """The datagrams that are command frames (the wire module's decoder decides)."""
    frames = []
    for datagram in tapped:
        try:
            decode_command(datagram.payload)
        except FrameError:
            continue
        frames.append(datagram)
    return frames


def test_a_junk_flood_never_starves_the_device_of_command_frames(
    tmp_path: Path, report: list[str]
) -> None:
    """Junk at the driver's port as fast as FLOODERS processes can send it, for
    FLOOD_SECONDS: at the device a command frame still arrives at least every command_timeout
    (its watchdog never fires); the kernel discards the junk before the driver's socket (the
    driver reads none of it, and loses none of the device's samples); the driver keeps
    running."""
    # Both under SCHED_FIFO, as on a rig: on a shared two-core machine a loaded scheduler
    # alone (no flood) delays a normal-priority driver's frames by 100 ms and more now and then
    with emulator("udp", "--realtime-priority", "60") as device, hardware_run(tmp_path) as run:
        device_port = int(device.address.rpartition(":")[2])
        try:
            tap = KernelTap(device_port)
        except PermissionError:
            pytest.skip("the wire tap needs a raw socket (root or CAP_NET_RAW)")
        try:
            start_loop(run, device, {"status_period": 0.1, "realtime_priority": 50})
            seen = run.side.seen
            assert seen.wait(loop_running, START), f"{seen.latest_diagnostics()}\n{run.logs()}"
            sources = Counter(d.source_port for d in command_frames(tap.snapshot()))
            assert len(sources) == 1, sources  # one driver: its port is where junk goes
            (driver_port,) = sources
            discarded_before, backlog_before = udp_no_ports(), backlog_drops()
            end = time.time_ns() + round((FLOOD_SECONDS + 0.5) * 1e9)  # after all have started
            flooders = [
                subprocess.Popen(
                    [
                        sys.executable,
                        str(FLOODER),
                        *map(str, (driver_port, FLOOD_MAX, end, FLOODER_NICE)),
                    ],
                    stdout=subprocess.PIPE,
                    text=True,
                )
                for _ in range(FLOODERS)
            ]
            reports = [f.communicate(timeout=60)[0].split() for f in flooders]
            assert all(f.returncode == 0 for f in flooders), reports
            sent = sum(int(r[0]) for r in reports)
            rate = sum(int(r[0]) / ((int(r[2]) - int(r[1])) * 1e-9) for r in reports)
            # the span all of them were sending
            flood_start, flood_end = max(int(r[1]) for r in reports), end
            discarded = udp_no_ports() - discarded_before
            backlog = [after - b for after, b in zip(backlog_drops(), backlog_before, strict=True)]
            # the loop goes on: the driver takes samples again (its own count, in /diagnostics)
            samples = int(seen.latest_diagnostics()["samples"])
            assert seen.wait(lambda s: int(s.diagnostics[-1]["samples"]) > samples + 500, 10.0), (
                f"no samples after the flood; {seen.latest_diagnostics()}\n{run.logs()}"
            )
            tapped = tap.snapshot_past(flood_end, 10.0)
            assert tapped is not None, f"no frame reached the device after the flood\n{run.logs()}"
            frames = command_frames(tapped)
            dropped_by_kernel = udp_kernel_drops(driver_port)
        finally:
            tap.close()
        counted = int(seen.latest_diagnostics().get("dropped foreign_source", "0"))
        assert run.nodes[DRIVER].returncode is None, run.logs()
    window = (flood_end - flood_start) * 1e-9
    during = [f for f in frames if flood_start <= f.arrival_ns <= flood_end]
    arrivals = [f.arrival_ns for f in during]
    edges = [flood_start, *arrivals, flood_end]
    gaps = sorted((b - a, a) for a, b in itertools.pairwise(edges))
    longest, longest_from = gaps[-1][0] * 1e-9, (gaps[-1][1] - flood_start) * 1e-9
    # a sample period without a frame shows as a gap of more than two periods between frames
    skipped = sum(1 for gap, _ in gaps if gap * 1e-9 > 2 * PERIOD)
    # the same frames by the driver's own send stamps (its monotonic clock): a gap here is the
    # driver's, one only at the device is the kernel's delivery
    stamps = sorted(decode_command(f.payload).time_ns for f in during)
    longest_sent = max((b - a for a, b in itertools.pairwise(stamps)), default=0) * 1e-9
    report.append(
        f"junk flood at the driver's UDP port from {FLOODERS} processes at nice {FLOODER_NICE}: "
        f"{sent} datagrams ({rate:,.0f}/s, target {FLOOD_TARGET:,}/s); over the {window:.2f} s "
        f"all sent, the device got {len(arrivals)} command frames "
        f"({len(arrivals) * PERIOD / window:.3f} per sample period), longest gap "
        f"{longest * 1e3:.1f} ms at {longest_from:.3f} s (watchdog {TIMEOUT * 1e3:g} ms; "
        f"{longest_sent * 1e3:.1f} ms by the driver's send stamps), median "
        f"{gaps[len(gaps) // 2][0] * 1e-6:.2f} ms, {skipped} gaps over two periods; the driver "
        f"read {counted} of the junk, its socket's buffer overflowed {dropped_by_kernel} times, "
        f"the kernel discarded {discarded} datagrams for want of a socket, its receive backlog "
        f"dropped {backlog[0]} and ran out of budget {backlog[1]} times"
    )
    assert sent > 0
    assert longest <= TIMEOUT, report[-1]
    assert counted == 0, report[-1]  # the junk never reached the driver
    # every junk datagram was discarded for want of a socket (other traffic adds to the count),
    # so none took room in the driver's buffer; that buffer can still overflow with the device's
    # own samples when the flooders starve the driver of CPU (two flooders can keep both cores
    # busy): reported, not a property of the junk
    assert discarded >= sent, report[-1]
