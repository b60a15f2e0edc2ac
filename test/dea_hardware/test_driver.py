"""The driver's loop over a real loopback UDP link, the device side a bare socket: commands go
out at once through the safety layer, a silent controller or device brings 0 V within a sample
period of its timeout, and the device's clock is mapped onto the host's for the stamps."""

from __future__ import annotations

import itertools
import math
import socket
from collections.abc import Iterator
from contextlib import contextmanager

import pytest

from dea_hardware.driver import DeviceClock, HardwareDriver
from dea_hardware.links import LinkClosedError, LinkError, UdpLink
from dea_hardware.safety import Fault, SafetyConfig, SafetyLayer
from dea_hardware.scaling import RigScaling
from dea_hardware.wire import (
    Command,
    DropReason,
    Sample,
    decode_command,
    encode_sample,
    is_newer,
)

LOOPBACK = "127.0.0.1"
PERIOD = 1e-3
RIG = RigScaling()
SESSION = 31337  # the device's boot session


class FakeClock:
    """A monotonic clock the test moves by hand."""

    def __init__(self) -> None:
        self.now = 100.0

    def __call__(self) -> float:
        return self.now


@contextmanager
def rig(
    config: SafetyConfig | None = None,
) -> Iterator[tuple[HardwareDriver, socket.socket, FakeClock]]:
    """A driver on a UDP link, the device's socket (connected to it) and the driver's clock."""
    device = socket.socket(socket.AF_INET, socket.SOCK_DGRAM)
    device.bind((LOOPBACK, 0))
    device.settimeout(2.0)
    link = UdpLink((LOOPBACK, 0), device.getsockname())
    device.connect(link.local_address)
    confirm_session(device)
    clock = FakeClock()
    driver = HardwareDriver(link, RIG, SafetyLayer(config), PERIOD, clock=clock)
    try:
        yield driver, device, clock
    finally:
        link.close()
        device.close()


def send_sample(
    device: socket.socket, sequence: int, position: float = 1e-4, session: int = SESSION
) -> None:
    code = RIG.adc_code(position)
    device.send(
        encode_sample(Sample(code, sequence, sequence * 1_000_000, adc_rail=False, session=session))
    )


def confirm_session(device: socket.socket, session: int = SESSION) -> None:
    """The two frames before sample 1 that make it the third of its session (adopted)."""
    for sequence in (2**32 - 2, 2**32 - 1):
        send_sample(device, sequence, session=session)


def received(device: socket.socket) -> Command:
    return decode_command(device.recv(64))


def last_received(device: socket.socket) -> Command:
    """The newest of the frames sent so far (at least one)."""
    frames = [device.recv(64)]
    device.setblocking(False)
    try:
        while True:
            frames.append(device.recv(64))
    except BlockingIOError:
        pass
    finally:
        device.settimeout(2.0)
    return decode_command(frames[-1])


def test_disabled_driver_sends_zero_with_the_output_disabled_and_ignores_commands() -> None:
    with rig() as (driver, device, _):
        assert driver.command(2000.0) is None
        assert driver.counts.commands_ignored == 1
        send_sample(device, 1)
        exchange = driver.exchange()
        assert exchange.reading is not None
        assert exchange.applied_voltage == 0.0
        frame = received(device)
        assert (frame.dac_code, frame.output_enabled) == (0, False)


def test_a_command_goes_out_at_once_through_the_safety_layer() -> None:
    """A sample, then a command: the frame carries the slew-limited, quantised voltage."""
    with rig() as (driver, device, clock):
        driver.enable()
        send_sample(device, 1)
        driver.exchange()
        received(device)  # the keepalive of the first exchange (0 V)
        clock.now += PERIOD
        sent = driver.command(3000.0)
        step = SafetyConfig().slew_rate * PERIOD
        assert sent == pytest.approx(min(3000.0, step), abs=RIG.dac_voltage(1))
        assert sent is not None
        assert sent <= 3000.0
        frame = received(device)
        assert frame.output_enabled
        assert RIG.dac_voltage(frame.dac_code) == sent
        assert driver.applied_voltage == sent


def test_exchange_sends_nothing_new_while_the_controller_answers_every_sample() -> None:
    """One frame per sample: the command's; the exchange adds one only when a period passes."""
    with rig() as (driver, device, clock):
        driver.enable()
        for k in range(1, 6):
            send_sample(device, k)
            clock.now += 0.3 * PERIOD
            driver.exchange()
            clock.now += 0.3 * PERIOD
            driver.command(100.0)
            clock.now += 0.4 * PERIOD
        assert driver.counts.frames_sent == 6  # 5 commands and the first exchange's keepalive


def test_a_silent_controller_brings_zero_volts_within_a_period_of_the_timeout() -> None:
    config = SafetyConfig()
    with rig(config) as (driver, device, clock):
        driver.enable()
        send_sample(device, 1)
        driver.exchange()
        driver.command(50.0)
        last_command = clock.now
        applied = []
        for k in range(2, 80):
            clock.now += PERIOD
            send_sample(device, k)
            exchange = driver.exchange()
            if exchange.applied_voltage is not None:
                applied.append((clock.now - last_command, exchange.applied_voltage))
        first_zero = next(t for t, v in applied if v == 0.0)
        assert config.command_timeout < first_zero <= config.command_timeout + PERIOD + 1e-9
        assert all(v > 0.0 for t, v in applied if t <= config.command_timeout)
        assert Fault.COMMAND_TIMEOUT in driver.faults()


def test_a_silent_device_still_gets_frames_and_zero_volts_after_the_sample_timeout() -> None:
    """No sample: every exchange times out after a period and sends; 0 V once samples stop."""
    config = SafetyConfig(command_timeout=10.0)
    with rig(config) as (driver, device, clock):
        driver.enable()
        send_sample(device, 1)
        driver.exchange()
        driver.command(50.0)
        sent = []
        for _ in range(70):
            clock.now += PERIOD
            exchange = driver.exchange()  # waits one real period for nothing
            assert exchange.reading is None
            sent.append(exchange.applied_voltage)
        assert sent[0] is not None
        assert sent[0] > 0.0
        assert sent[-1] == 0.0
        assert Fault.SAMPLE_TIMEOUT in driver.faults()
        assert driver.counts.frames_sent >= 70


def test_a_sample_at_the_rail_latches_zero_volts_until_reset() -> None:
    with rig() as (driver, device, clock):
        driver.enable()
        send_sample(device, 1)
        driver.exchange()
        driver.command(500.0)
        clock.now += PERIOD
        device.send(encode_sample(Sample(RIG.adc_highest, 2, 2_000_000, session=SESSION)))
        exchange = driver.exchange()
        assert exchange.reading is not None
        assert exchange.reading.at_rail
        assert exchange.applied_voltage == 0.0
        assert Fault.SENSOR_FAULT in driver.faults()
        clock.now += PERIOD
        send_sample(device, 3)
        driver.exchange()
        assert driver.command(500.0) == 0.0  # latched
        assert Fault.SENSOR_FAULT not in driver.reset()
        clock.now += PERIOD
        send_sample(device, 4)
        driver.exchange()
        sent = driver.command(500.0)
        assert sent is not None
        assert sent > 0.0


def test_emergency_stop_sends_zero_at_once_and_holds_it_until_reset() -> None:
    with rig() as (driver, device, clock):
        driver.enable()
        send_sample(device, 1)
        driver.exchange()
        received(device)
        clock.now += PERIOD
        assert driver.command(500.0) == pytest.approx(500.0, abs=0.2)
        received(device)
        assert driver.emergency_stop() == 0.0
        assert received(device).dac_code == 0
        for k in range(2, 5):
            clock.now += PERIOD
            send_sample(device, k)
            driver.exchange()
            assert driver.command(4000.0) == 0.0
        driver.reset()
        clock.now += PERIOD
        sent = driver.command(500.0)
        assert sent is not None
        assert sent > 0.0


def test_a_broken_link_raises_holds_zero_and_recovers_on_a_new_link() -> None:
    with rig() as (driver, device, clock):
        driver.enable()
        send_sample(device, 1)
        driver.exchange()
        driver.command(500.0)
        driver.link.close()
        with pytest.raises(LinkClosedError):
            driver.exchange()
        assert driver.link_down
        assert driver.applied_voltage == 0.0
        assert driver.disable() == 0.0  # nothing can be sent; not an error
        new = UdpLink((LOOPBACK, 0), device.getsockname())
        device.connect(new.local_address)
        driver.link_restored(new)
        driver.enable()
        assert not driver.link_down
        clock.now += PERIOD
        for k in (2, 3, 4):  # a new link adopts the session afresh
            send_sample(device, k)
        driver.exchange()
        clock.now += PERIOD
        sent = driver.command(500.0)
        assert sent is not None
        assert sent > 0.0
        assert driver.counts.link_errors == 2


def test_drops_are_counted_across_links() -> None:
    with rig() as (driver, device, _):
        device.send(b"garbage")
        driver.exchange()
        new = UdpLink((LOOPBACK, 0), device.getsockname())
        device.connect(new.local_address)
        old = driver.link
        driver.link_restored(new)
        old.close()
        device.send(b"more garbage")
        driver.exchange()
        assert driver.drops()[DropReason.MAGIC] == 2
        assert driver.drops()[DropReason.UNCONFIRMED_SESSION] == 2  # confirm_session's


def test_a_bad_sample_period_is_refused() -> None:
    with rig() as (driver, _, _), pytest.raises(ValueError, match="sample_period"):
        HardwareDriver(driver.link, RIG, SafetyLayer(), 0.0)


def test_link_error_is_a_runtime_error_with_the_reason() -> None:
    with pytest.raises(LinkError, match="cannot bind"):
        UdpLink(("203.0.113.1", 0), (LOOPBACK, 9))


# -- the device clock --------------------------------------------------------------------------


def test_device_clock_stamps_the_instant_of_sampling_not_of_arrival() -> None:
    """Samples 1 ms apart arriving with 0-0.9 ms of jitter are stamped 1 ms apart."""
    clock = DeviceClock()
    jitter = [0.0, 0.9, 0.1, 0.5, 0.0, 0.3, 0.8, 0.0]
    base = 5_000_000_000
    stamps = [
        clock.stamp(k * 1_000_000, base + k * 1_000_000 + round(j * 1e6))
        for k, j in enumerate(jitter)
    ]
    assert all(b - a == 1_000_000 for a, b in itertools.pairwise(stamps))
    assert stamps[0] == base


def test_device_clock_follows_a_drifting_device_and_never_goes_back() -> None:
    clock = DeviceClock(window_ns=100_000_000)
    stamps = []
    for k in range(2000):  # 2 s at 1 kHz, the device's clock 100 ppm slow
        device = k * 1_000_000
        taken = 10**9 + round(device * 1.0001)  # on the host's clock
        arrival = taken + (300_000 if k % 7 else 0)  # most samples 0.3 ms late
        stamps.append((clock.stamp(device, arrival), taken))
    assert all(b[0] > a[0] for a, b in itertools.pairwise(stamps))
    # the offset is re-estimated every window: off by at most the drift over two windows
    assert max(abs(stamp - taken) for stamp, taken in stamps) <= 2 * 100_000_000 * 1e-4


def test_device_clock_starts_afresh_when_the_device_restarts() -> None:
    clock = DeviceClock()
    clock.stamp(9_000_000_000, 10_000_000_000)
    after = clock.stamp(0, 10_001_000_000)  # the device's clock restarted at 0
    assert after == 10_001_000_000


@pytest.mark.parametrize("voltage", [0.0, 1e-3, 1234.5678, 3999.99, 4000.0, math.pi * 1000])
def test_the_applied_voltage_is_the_dac_codes_and_never_above_the_command(voltage: float) -> None:
    assert RIG.dac_voltage(RIG.dac_code(voltage)) <= voltage


# -- sessions (wire protocol v2) ---------------------------------------------------------------


def test_commands_address_the_device_session_once_heard_in_a_host_session_newer_than_echoed() -> (
    None
):
    """Before any sample: no session (a device drops those 0 V frames). After: the device's
    boot session, and a host session newer than the one the device echoes (a restarted driver
    is never older than the one before it), its sequence starting again."""
    with rig() as (fixture, device, clock):
        # this wall clock (ms) is behind the session a previous driver left on the device
        driver = HardwareDriver(
            fixture.link, RIG, SafetyLayer(), PERIOD, clock=clock, wall_clock_ms=lambda: 5_000
        )
        driver.disable()
        first = received(device)
        assert (first.session, first.peer_session) == (0, 0)
        echoed = 10_000
        device.send(encode_sample(Sample(100, 1, 1_000_000, session=SESSION, peer_session=echoed)))
        clock.now += PERIOD
        driver.exchange()  # a keepalive is due
        host_session, device_session = driver.sessions
        assert device_session == SESSION
        assert host_session == echoed + 1
        assert is_newer(host_session, echoed)
        frame = received(device)
        assert (frame.session, frame.peer_session, frame.sequence) == (host_session, SESSION, 1)


def test_a_device_reboot_disarms_the_output_and_is_counted() -> None:
    """A new device session (adopted by the link after three frames) is a reboot: 0 V until a
    fresh command, the output then ramps up again; commands go to the new boot."""
    with rig() as (driver, device, clock):
        driver.enable()
        send_sample(device, 1)
        driver.exchange()
        for _ in range(5):
            clock.now += PERIOD
            driver.command(4000.0)
        assert driver.applied_voltage > 1000.0
        rebooted = SESSION + 1
        for k in (1, 2, 3):  # its sequence starts again
            send_sample(device, k, session=rebooted)
        clock.now += PERIOD
        exchange = driver.exchange()
        assert exchange.reading is not None
        assert exchange.applied_voltage == 0.0
        assert driver.counts.device_reboots == 1
        assert driver.sessions[1] == rebooted
        frame = last_received(device)
        assert (frame.dac_code, frame.peer_session, frame.sequence) == (0, rebooted, 1)
        clock.now += PERIOD
        assert driver.command(4000.0) == pytest.approx(SafetyConfig().slew_rate * PERIOD, abs=1.0)


def test_disabled_sends_the_dac_code_of_zero_volts_on_a_bipolar_dac() -> None:
    """On a -10..10 V DAC code 0 is -10 kV; disabled must send the code of 0 V."""
    bipolar = RigScaling(dac_min_volts=-10.0, dac_max_volts=10.0)
    device = socket.socket(socket.AF_INET, socket.SOCK_DGRAM)
    device.bind((LOOPBACK, 0))
    device.settimeout(2.0)
    link = UdpLink((LOOPBACK, 0), device.getsockname())
    try:
        driver = HardwareDriver(link, bipolar, SafetyLayer(), PERIOD, clock=FakeClock())
        assert driver.disable() == bipolar.dac_voltage(bipolar.zero_code)
        frame = decode_command(device.recv(64))
        assert frame.dac_code == bipolar.zero_code == 32767
        assert not frame.output_enabled
        assert abs(bipolar.dac_voltage(frame.dac_code)) < 1.0
    finally:
        link.close()
        device.close()
