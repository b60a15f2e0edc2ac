"""The driver's loop over a real loopback UDP link, the device side a bare socket: commands go
out at once through the safety layer, a silent controller or device brings 0 V within a sample
period of its timeout, and the device's clock is mapped onto the host's for the stamps. A flood
of commands is coalesced to one frame per sample (checked over a fake link that records every
frame, with the fake clock: how many frames per sample is the point, not the socket)."""

from __future__ import annotations

import functools
import itertools
import math
import socket
from collections.abc import Callable, Iterator
from contextlib import contextmanager

import pytest

from dea_hardware.driver import DeviceClock, HardwareDriver
from dea_hardware.links import LinkClosedError, LinkError, UdpLink
from dea_hardware.safety import Fault, SafetyConfig, SafetyLayer
from dea_hardware.scaling import RigScaling
from dea_hardware.wire import (
    Command,
    DropCounts,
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


def test_device_clock_starts_afresh_for_a_new_boot_session_whose_clock_is_not_yet_back() -> None:
    """A device that ran 0.6 s reboots; the new one's first sample read says 0.65 s of its
    own clock (its clock has not gone back past the old one's): a new session, so its
    samples are stamped when taken (an offset kept from the old boot stamped them 0.7 s in the
    past, held at the last stamp, and every command answering them was stale)."""
    clock = DeviceClock()
    old_start, new_start = 10_000_000_000, 10_700_000_000  # on the host's clock
    for k in range(600):
        clock.stamp(k * 1_000_000, old_start + k * 1_000_000, session=1)
    stamps = [
        clock.stamp(d, new_start + d, session=2) for d in range(650_000_000, 660_000_000, 1_000_000)
    ]
    assert stamps == list(range(new_start + 650_000_000, new_start + 660_000_000, 1_000_000))


@pytest.mark.parametrize("voltage", [0.0, 1e-3, 1234.5678, 3999.99, 4000.0, math.pi * 1000])
def test_the_applied_voltage_is_the_dac_codes_and_never_above_the_command(voltage: float) -> None:
    assert RIG.dac_voltage(RIG.dac_code(voltage)) <= voltage


# -- coalescing: at most one command frame per device sample ------------------------------------


class RecordingLink:
    """A link whose device is the test: samples handed in by hand, every frame kept with the
    fake clock's time."""

    def __init__(self, clock: FakeClock) -> None:
        self.clock = clock
        self.pending: list[Sample] = []
        self.frames: list[tuple[float, Command]] = []
        self._drops = DropCounts()

    @property
    def drops(self) -> DropCounts:
        return self._drops

    def send(self, command: Command) -> None:
        self.frames.append((self.clock.now, command))

    def receive(self, timeout: float) -> Sample | None:
        del timeout
        return self.pending.pop(0) if self.pending else None

    def close(self) -> None:
        pass


@contextmanager
def recorded_rig(
    config: SafetyConfig | None = None,
) -> Iterator[tuple[HardwareDriver, RecordingLink, FakeClock]]:
    clock = FakeClock()
    link = RecordingLink(clock)
    yield HardwareDriver(link, RIG, SafetyLayer(config), PERIOD, clock=clock), link, clock


def sample_arrives(driver: HardwareDriver, link: RecordingLink, sequence: int) -> None:
    code = RIG.adc_code(1e-4)
    link.pending.append(Sample(code, sequence, sequence * 1_000_000, adc_rail=False))
    assert driver.exchange().reading is not None


class ScheduledLink(RecordingLink):
    """A recording link whose waits pass on the fake clock through a schedule of events: a
    sample arriving (returned by receive) or the controller's thread commanding (run then)."""

    def __init__(self, clock: FakeClock) -> None:
        super().__init__(clock)
        self.events: list[tuple[float, Callable[[], Sample | None]]] = []

    def receive(self, timeout: float) -> Sample | None:
        end = self.clock.now + timeout
        self.events.sort(key=lambda event: event[0])
        while self.events and self.events[0][0] <= end:
            at, happen = self.events.pop(0)
            self.clock.now = max(self.clock.now, at)
            sample = happen()
            if sample is not None:
                return sample
        self.clock.now = end
        return None


def test_a_controller_that_misses_answers_leaves_no_gap_between_frames_over_a_period() -> None:
    """Samples every period; the controller answers two in three, 0.1 periods late, and misses
    the third: a keepalive goes out one period after the last frame, so no gap between frames
    exceeds a sample period (the wait for the next sample alone left gaps of 1.9 periods)."""
    clock = FakeClock()
    link = ScheduledLink(clock)
    driver = HardwareDriver(link, RIG, SafetyLayer(), PERIOD, clock=clock)
    driver.enable()
    start = clock.now
    code = RIG.adc_code(1e-4)
    for k in range(1, 61):
        at = start + k * PERIOD
        link.events.append((at, functools.partial(Sample, code, k, k * 1_000_000)))
        if k % 3:
            link.events.append((at + 0.1 * PERIOD, lambda: driver.command(500.0) and None))
    while clock.now < start + 60 * PERIOD:
        driver.exchange()
    times = [t for t, _ in link.frames if t > start + 2 * PERIOD]
    gaps = [b - a for a, b in itertools.pairwise(times)]
    assert max(gaps) <= PERIOD + 1e-9, max(gaps) / PERIOD
    assert len(times) <= 2 * 58  # an answer and a keepalive per period at most


def volts(frame: Command) -> float:
    return RIG.dac_voltage(frame.dac_code)


def test_a_burst_of_ten_commands_per_sample_sends_one_frame_per_sample_the_newest_winning() -> None:
    """Ten commands 0.05 ms apart after each sample: the first goes at once, the other nine
    become the target in turn; when the burst stops, the keepalive carries the newest."""
    with recorded_rig() as (driver, link, clock):
        driver.enable()
        sample_arrives(driver, link, 1)  # the keepalive of the first exchange
        before = len(link.frames)
        for k in range(2, 52):
            clock.now += 0.1 * PERIOD
            for j in range(10):
                driver.command(1000.0 + 10.0 * j)  # the newest is 1090 V
                clock.now += 0.05 * PERIOD
            clock.now += 0.4 * PERIOD
            sample_arrives(driver, link, k)
        frames = link.frames[before:]
        assert len(frames) == 50  # one per sample period, no keepalive on top
        assert driver.counts.commands_coalesced == 50 * 9
        clock.now += PERIOD
        sample_arrives(driver, link, 52)  # no command for a period: the keepalive
        assert len(link.frames) == before + 51
        assert volts(link.frames[-1][1]) == RIG.dac_voltage(RIG.dac_code(1090.0))


def test_a_coalesced_command_goes_out_with_the_keepalive_when_no_newer_command_comes() -> None:
    with recorded_rig() as (driver, link, clock):
        driver.enable()
        sample_arrives(driver, link, 1)
        clock.now += 0.3 * PERIOD
        first = driver.command(100.0)
        assert first is not None
        clock.now += 0.1 * PERIOD
        assert driver.command(300.0) is None  # coalesced
        sent = len(link.frames)
        clock.now += 0.6 * PERIOD
        sample_arrives(driver, link, 2)  # 0.7 periods since the last frame: none due yet
        assert len(link.frames) == sent
        clock.now += PERIOD
        sample_arrives(driver, link, 3)  # the controller stayed silent: the keepalive
        assert len(link.frames) == sent + 1
        assert volts(link.frames[-1][1]) == RIG.dac_voltage(RIG.dac_code(300.0))


def test_a_non_finite_command_in_a_burst_drops_to_zero_at_once() -> None:
    """Coalescing never holds back a drop to 0 V, and a flood of NaN sends it once."""
    with recorded_rig() as (driver, link, clock):
        driver.enable()
        sample_arrives(driver, link, 1)
        clock.now += 0.3 * PERIOD
        driver.command(500.0)
        sent = len(link.frames)
        for _ in range(100):
            clock.now += 0.001 * PERIOD
            driver.command(math.nan)
        assert len(link.frames) == sent + 1
        assert link.frames[-1][1].dac_code == 0


def test_a_flood_of_zero_to_4_kv_steps_never_moves_a_frame_faster_than_the_slew_rate() -> None:
    config = SafetyConfig()
    with recorded_rig(config) as (driver, link, clock):
        driver.enable()
        sample_arrives(driver, link, 1)
        for k in range(2, 202):
            for j in range(10):
                clock.now += 0.05 * PERIOD * (1 + j % 3)  # 0.05-0.15 ms apart
                driver.command(4000.0 if (k + j) % 2 else 0.0)
            sample_arrives(driver, link, k)
        frames = link.frames
        assert len(frames) <= 201 + 1  # a frame per sample, a keepalive at most at the start
        for (t0, a), (t1, b) in itertools.pairwise(frames):
            assert abs(volts(b) - volts(a)) <= config.slew_rate * (t1 - t0) + RIG.dac_voltage(1)
        assert max(volts(f) for _, f in frames) > 0.0  # the commands did act


def test_the_snapshot_matches_the_counters_and_is_a_copy() -> None:
    with recorded_rig() as (driver, link, clock):
        driver.enable()
        sample_arrives(driver, link, 1)
        driver.command(100.0)
        driver.command(200.0)
        driver.emergency_stop()
        snap = driver.snapshot()
        assert (snap.counts.commands_received, snap.counts.commands_coalesced) == (2, 1)
        assert snap.counts.frames_sent == len(link.frames)
        assert snap.faults_raised == {"EMERGENCY_STOP": 1}
        assert Fault.EMERGENCY_STOP in snap.faults
        clock.now += PERIOD
        sample_arrives(driver, link, 2)
        assert snap.counts.samples == 1  # taken then, not a view of the live counters
        snap.faults_raised["X"] = 1
        assert "X" not in driver.snapshot().faults_raised


def test_an_internal_error_sends_zero_with_the_output_disabled_and_latches_until_reset() -> None:
    with recorded_rig() as (driver, link, clock):
        driver.enable()
        sample_arrives(driver, link, 1)
        clock.now += 0.3 * PERIOD
        driver.command(800.0)
        assert driver.internal_error() == 0.0
        _, frame = link.frames[-1]
        assert (frame.dac_code, frame.output_enabled) == (0, False)
        for k in range(2, 6):
            clock.now += PERIOD
            sample_arrives(driver, link, k)
            assert driver.command(800.0) == 0.0
        driver.reset()
        clock.now += PERIOD
        sample_arrives(driver, link, 6)
        sent = driver.command(800.0)
        assert sent is not None
        assert sent > 0.0


def test_a_slew_in_progress_adds_no_frame_of_its_own_at_a_sample() -> None:
    """A 0 -> 4 kV step answered every sample ramps over four samples, one frame per sample:
    the ramp's progress at a sample waits for that sample's answer (sent at once)."""
    config = SafetyConfig()
    with recorded_rig(config) as (driver, link, clock):
        driver.enable()
        sample_arrives(driver, link, 1)
        before = len(link.frames)
        for k in range(2, 12):
            clock.now += 0.3 * PERIOD
            driver.command(4000.0)
            clock.now += 0.7 * PERIOD
            sample_arrives(driver, link, k)
        frames = link.frames[before:]
        assert len(frames) == 10
        ramp = [volts(f) for _, f in frames]
        assert (
            ramp[0]
            < ramp[1]
            < ramp[2]
            < ramp[3]
            < ramp[-1]
            == RIG.dac_voltage(RIG.dac_code(4000.0))
        )
        for (t0, a), (t1, b) in itertools.pairwise(frames):
            assert volts(b) - volts(a) <= config.slew_rate * (t1 - t0) + RIG.dac_voltage(1)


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


def test_the_wait_for_a_sample_ends_when_a_watchdog_runs_out_not_a_period_later() -> None:
    """With a command 49.6 ms old, the driver waits 0.4 ms (not a period) for the next sample,
    and the exchange after that wait sends 0 V: the timeout's 0 V goes out when it is due."""
    config = SafetyConfig()
    with recorded_rig(config) as (driver, link, clock):
        driver.enable()
        sample_arrives(driver, link, 1)
        driver.command(1000.0)
        clock.now += config.command_timeout - 0.8 * PERIOD
        sample_arrives(driver, link, 2)  # keeps the sample watchdog fed; a keepalive goes
        clock.now += 0.4 * PERIOD  # the command is 49.6 ms old; the next keepalive is 0.6 away
        asked: list[float] = []

        def nothing_comes(timeout: float) -> Sample | None:
            asked.append(timeout)
            clock.now += timeout  # the whole wait passes
            return None

        link.receive = nothing_comes  # type: ignore[method-assign]
        exchange = driver.exchange()
        assert asked == [pytest.approx(0.4 * PERIOD, abs=5e-5)]
        assert exchange.applied_voltage == 0.0
        assert Fault.COMMAND_TIMEOUT in exchange.faults


def test_the_wait_for_a_sample_ends_when_a_keepalive_is_due() -> None:
    """A frame went out 0.3 periods ago and no sample comes: the driver waits 0.7 periods, not
    one, and then sends a keepalive: no gap between frames is longer than a sample period."""
    with recorded_rig() as (driver, link, clock):
        driver.enable()
        sample_arrives(driver, link, 1)
        driver.command(1000.0)
        frames = len(link.frames)
        clock.now += 0.3 * PERIOD
        asked: list[float] = []

        def nothing_comes(timeout: float) -> Sample | None:
            asked.append(timeout)
            clock.now += timeout
            return None

        link.receive = nothing_comes  # type: ignore[method-assign]
        exchange = driver.exchange()
        assert asked == [pytest.approx(0.7 * PERIOD, abs=5e-5)]
        assert exchange.applied_voltage is not None
        assert len(link.frames) == frames + 1


def test_a_device_holding_a_newer_host_session_makes_the_driver_step_past_it() -> None:
    """The device's samples echo a host session newer than the driver's (forged frames took
    the device's command side, or another host did): the driver picks a newer one, so that the
    device takes its commands again; an echo of 0 (nobody adopted yet) or of its own changes
    nothing."""
    with rig() as (fixture, device, clock):
        driver = HardwareDriver(
            fixture.link, RIG, SafetyLayer(), PERIOD, clock=clock, wall_clock_ms=lambda: 5_000
        )
        driver.disable()
        received(device)

        def sample(sequence: int, echo: int) -> None:
            device.send(
                encode_sample(Sample(100, sequence, sequence, session=SESSION, peer_session=echo))
            )
            clock.now += PERIOD
            driver.exchange()

        sample(1, 0)
        ours, _ = driver.sessions
        sample(2, 0)
        sample(3, ours)
        assert driver.sessions[0] == ours
        assert driver.counts.host_sessions_renewed == 0
        forged = ours + 1000
        sample(4, forged)
        renewed, _ = driver.sessions
        assert is_newer(renewed, forged)
        assert driver.counts.host_sessions_renewed == 1
        sample(5, ours)  # the device still echoes the forged or an older one: no churn
        assert driver.sessions[0] == renewed
