"""The device emulator as its own process, over a real UDP socket and a real pty: it answers
the wire protocol like the rig (the DAC code sets the voltage, the model moves, the ADC code
comes back)."""

from __future__ import annotations

import subprocess
import sys
import time
from collections.abc import Iterator
from contextlib import contextmanager

from dea_hardware.links import DeviceLink, SerialLink, UdpLink
from dea_hardware.scaling import RigScaling
from dea_hardware.wire import Command

RIG = RigScaling()


@contextmanager
def emulator(*args: str) -> Iterator[tuple[subprocess.Popen[str], str]]:
    """The emulator process and the address line it printed once ready."""
    process = subprocess.Popen(
        [sys.executable, "-m", "dea_hardware.device_emulator", *args],
        stdout=subprocess.PIPE,
        stderr=subprocess.STDOUT,
        text=True,
    )
    try:
        assert process.stdout is not None
        ready = process.stdout.readline().split()
        assert len(ready) == 2, ready
        yield process, ready[1]
    finally:
        process.terminate()
        process.wait(timeout=10)


def drive(link: DeviceLink, voltage: float, seconds: float) -> list[float]:
    """Command ``voltage`` once per received sample for ``seconds``; the positions, m."""
    positions: list[float] = []
    end = time.monotonic() + seconds
    sequence = 0
    while time.monotonic() < end:
        sample = link.receive(timeout=1.0)
        assert sample is not None, "the emulator stopped sampling"
        positions.append(RIG.position(sample.adc_code))
        sequence += 1
        link.send(Command(RIG.dac_code(voltage), sequence, time.monotonic_ns()))
    return positions


def check_tracks(link: DeviceLink) -> None:
    """At rest at 0 V; at 2 kV it extends by tens of micrometres (eq. 15, Table 1)."""
    rest = drive(link, 0.0, 0.2)
    assert max(abs(p) for p in rest) < 2e-6
    extended = drive(link, 2000.0, 0.5)
    assert 20e-6 < extended[-1] < 200e-6
    assert extended[-1] > extended[len(extended) // 4]  # still moving up under the step


def test_emulator_over_udp() -> None:
    link = UdpLink(("127.0.0.1", 0), ("127.0.0.1", 9))
    host = "{}:{}".format(*link.local_address)
    try:
        with emulator("udp", "--bind", "127.0.0.1:0", "--host", host) as (process, address):
            name, _, port = address.rpartition(":")
            link.device = (name, int(port))
            check_tracks(link)
        output = process.stdout.read() if process.stdout else ""
        assert "dropped: none" in output
    finally:
        link.close()


def test_emulator_over_a_pty() -> None:
    with emulator("serial") as (_, path):
        link = SerialLink(path)
        try:
            check_tracks(link)
        finally:
            link.close()


def test_emulator_answers_whoever_commands_it_and_samples_on_a_grid() -> None:
    """Without --host it sends to the newest commander; sample times are whole periods."""
    link = UdpLink(("127.0.0.1", 0), ("127.0.0.1", 9))
    try:
        with emulator("udp", "--bind", "127.0.0.1:0") as (_, address):
            name, _, port = address.rpartition(":")
            link.device = (name, int(port))
            assert link.receive(timeout=0.2) is None  # it does not know us yet
            link.send(Command(0, 1, time.monotonic_ns()))
            samples = [link.receive(timeout=1.0) for _ in range(50)]
        times = [s.time_ns for s in samples if s is not None]
        assert len(times) == 50
        assert all(t % 1_000_000 == times[0] % 1_000_000 for t in times)
    finally:
        link.close()


def test_emulator_drives_zero_volts_when_commands_stop() -> None:
    """Its watchdog: 2 kV while commanded; the output-enabled flag falls once commands stop."""
    with emulator("serial", "--watchdog", "0.05") as (_, path):
        link = SerialLink(path)
        try:
            drive(link, 2000.0, 0.2)
            flags = []
            end = time.monotonic() + 0.3
            while time.monotonic() < end:
                sample = link.receive(timeout=1.0)
                assert sample is not None
                flags.append((time.monotonic(), sample.output_enabled))
        finally:
            link.close()
    assert flags[0][1]
    assert not flags[-1][1]


def test_emulator_refuses_an_address_in_use_with_the_reason() -> None:
    with emulator("udp", "--bind", "127.0.0.1:0") as (_, address):
        taken = subprocess.run(
            [sys.executable, "-m", "dea_hardware.device_emulator", "udp", "--bind", address],
            capture_output=True,
            text=True,
            timeout=30,
            check=False,
        )
    assert taken.returncode == 2
    assert "cannot bind" in taken.stderr
    assert "Traceback" not in taken.stderr
