"""A junk flood at the driver's UDP port does not starve the device of command frames.

hardware_driver runs a loop with the device emulator; another process sends junk datagrams
at the driver's port as fast as it can (bounded in count and time, loopback only). The
device's side of the wire is watched by a passive tap (kernel arrival times): its watchdog
(command_timeout) must never go without a frame, and the driver must count the junk it read
as dropped. The flood's rate, the longest gap between frames at the device and what the
driver read or the kernel dropped are printed in the test summary.

What it cannot show on this two-core machine: the driver runs under SCHED_FIFO (as on a rig;
at normal priority a loaded scheduler alone delays its frames by over 100 ms now and then),
and one Python flooder on the other core then sends slower than the driver reads, so the
socket is seldom full for long and a receive loop without a bound would pass here too (it
did, at 112,000/s; at normal priority it left the device 298 ms without a frame). The bound
itself is proven deterministically in test/dea_hardware/test_links.py.
"""

from __future__ import annotations

import itertools
import subprocess
import sys
from collections import Counter
from pathlib import Path

import pytest

from dea_hardware.wire import FrameError, decode_command
from dea_hardware.wire_tap import udp_kernel_drops

from .hardware_harness import DRIVER, Seen, emulator, hardware_run, start_loop
from .kernel_tap import KernelTap, Tapped

START = 30.0  # s for a loop to come up on a busy machine
TIMEOUT = 0.05  # s: command_timeout, and the emulator's watchdog (defaults)
FLOOD_SECONDS = 3.0
FLOOD_MAX = 3_000_000  # datagrams
# Junk of several lengths (none a valid frame but by a 2^-32 CRC chance), sent in a loop;
# prints the count and the flood's start and end (time.time_ns()).
FLOODER = """
import os, socket, sys, time
port, limit, seconds = int(sys.argv[1]), int(sys.argv[2]), float(sys.argv[3])
junk = [os.urandom(n) for n in (0, 1, 7, 24, 31, 32, 33, 64, 100, 512)] * 4
s = socket.socket(socket.AF_INET, socket.SOCK_DGRAM)
destination = ("127.0.0.1", port)
sent = 0
start = time.time_ns()
end = start + int(seconds * 1e9)
while sent < limit and time.time_ns() < end:
    for datagram in junk:
        try:
            s.sendto(datagram, destination)
        except OSError:
            pass  # e.g. ENOBUFS: the flood goes on
    sent += len(junk)
print(sent, start, time.time_ns(), flush=True)
"""


def loop_running(seen: Seen) -> bool:
    """A second of samples, and the driver applying a voltage."""
    return len(seen.displacement) > 1000 and any(v > 100.0 for _, v in seen.applied[-50:])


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
    """Junk at the driver's port as fast as one process can send it, for FLOOD_SECONDS: at
    the device a command frame still arrives at least every command_timeout (its watchdog
    never fires), the driver counts the junk it read as foreign_source drops, and keeps
    running."""
    # Both under SCHED_FIFO, as on a rig: on this shared two-core machine a loaded scheduler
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
            assert seen.wait(loop_running, START), run.logs()
            sources = Counter(d.source_port for d in command_frames(tap.snapshot()))
            assert len(sources) == 1, sources  # one driver: its port is where junk goes
            (driver_port,) = sources
            flood = subprocess.run(
                [sys.executable, "-c", FLOODER, *map(str, (driver_port, FLOOD_MAX, FLOOD_SECONDS))],
                capture_output=True,
                text=True,
                timeout=60,
                check=True,
            )
            sent, flood_start, flood_end = map(int, flood.stdout.split())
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
    rate = sent / ((flood_end - flood_start) * 1e-9)
    arrivals = [f.arrival_ns for f in frames if flood_start <= f.arrival_ns <= flood_end]
    edges = [flood_start, *arrivals, flood_end]
    gaps = sorted((b - a, a) for a, b in itertools.pairwise(edges))
    longest, longest_from = gaps[-1][0] * 1e-9, (gaps[-1][1] - flood_start) * 1e-9
    report.append(
        f"junk flood at the driver's UDP port: {sent} datagrams in "
        f"{(flood_end - flood_start) * 1e-9:.2f} s ({rate:,.0f}/s); the device got "
        f"{len(arrivals)} command frames meanwhile ({len(arrivals) / FLOOD_SECONDS:.0f}/s), "
        f"longest gap {longest * 1e3:.1f} ms from {longest_from:.3f} s into the flood (watchdog "
        f"{TIMEOUT * 1e3:g} ms), median {gaps[len(gaps) // 2][0] * 1e-6:.2f} ms; the driver "
        f"read and counted {counted} (foreign_source), the kernel dropped {dropped_by_kernel} "
        "(socket buffer full)"
    )
    assert sent > 0
    assert longest <= TIMEOUT, report[-1]
    assert 0 < counted <= sent, report[-1]
