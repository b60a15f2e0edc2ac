"""The device emulator as its own process, over a real UDP socket and a real pty: it answers
the wire protocol like the rig (the DAC code sets the voltage, the model moves, the ADC code
comes back), and it keeps the device contract of the package README: commands only from its
host, for its boot, in session and in sequence, never above its DAC ceiling."""

from __future__ import annotations

import os
import select
import socket
import subprocess
import sys
import time
from collections.abc import Iterator
from contextlib import contextmanager
from pathlib import Path

import pytest

from dea_hardware.device_emulator import Rig, default_dac_ceiling
from dea_hardware.links import DeviceLink, SerialLink, UdpLink
from dea_hardware.scaling import RigScaling
from dea_hardware.wire import (
    Command,
    DropCounts,
    Sample,
    SampleReceiver,
    encode_command,
    slip_encode,
)
from rigkit.emulator import emulator_process as emulator
from rigkit.emulator import exit_output, exit_report
from rigkit.fuzz import extreme_frames
from rigkit.wire_tap import udp_kernel_drops

RIG = RigScaling()
HOST_SESSION = 7_000


@contextmanager
def udp_emulator(*args: str) -> Iterator[tuple[subprocess.Popen[str], UdpLink]]:
    """An emulator whose ``--host`` is a link of this test's."""
    # a free port for the link, known before the emulator's (the link is connected to it)
    with socket.socket(socket.AF_INET, socket.SOCK_DGRAM) as probe:
        probe.bind(("127.0.0.1", 0))
        local = probe.getsockname()
    host = "{}:{}".format(*local)
    with emulator("udp", "--bind", "127.0.0.1:0", "--host", host, *args) as (process, address):
        name, _, port = address.rpartition(":")
        link = UdpLink(local, (name, int(port)))
        try:
            yield process, link
        finally:
            link.close()


class Host:
    """The test as the device's host: it learns the boot session from the samples and sends
    in-sequence commands of its own session addressed to it, as the driver does."""

    def __init__(self, link: DeviceLink, session: int = HOST_SESSION) -> None:
        self.link = link
        self.session = session
        self.sequence = 0
        self.device_session = 0
        self.last: Sample | None = None

    def sample(self) -> Sample:
        # a stall, not a rate: on a loaded machine the emulator samples late, it does not stop
        sample = self.link.receive(timeout=10.0)
        assert sample is not None, "the emulator stopped sampling (none for 10 s)"
        self.device_session, self.last = sample.session, sample
        return sample

    def command(self, dac_code: int, *, enabled: bool = True, peer: int | None = None) -> Command:
        """The next command of this host for the device it heard, or for ``peer`` (sent)."""
        self.sequence += 1
        command = Command(
            dac_code,
            self.sequence,
            time.monotonic_ns(),
            output_enabled=enabled,
            session=self.session,
            peer_session=self.device_session if peer is None else peer,
        )
        self.link.send(command)
        return command

    def answer(
        self, count: int, dac_code: int, *, enabled: bool = True, peer: int | None = None
    ) -> list[Sample]:
        """``count`` samples, each answered with a command; the samples."""
        samples = []
        for _ in range(count):
            samples.append(self.sample())
            self.command(dac_code, enabled=enabled, peer=peer)
        return samples

    def listen(self, count: int) -> list[Sample]:
        """``count`` samples, unanswered."""
        return [self.sample() for _ in range(count)]

    def drain(self) -> None:
        """Drop the samples taken before the emulator read what was sent so far.

        Those already received, and two more: the one that may be on its way, and the one it
        takes before reading the commands that came in since its last tick.
        """
        while self.link.receive(timeout=0.0) is not None:
            pass
        self.listen(2)

    def answer_until(self, dac_code: int, *, enabled: bool = True, limit: int = 500) -> Sample:
        """Answer samples with commands until one shows the output as ``enabled``."""
        for _ in range(limit):
            sample = self.sample()
            if sample.output_enabled == enabled:
                return sample
            self.command(dac_code, enabled=enabled)
        raise AssertionError(f"no sample with the output {enabled} in {limit}")


def drive(host: Host, voltage: float, samples: int) -> tuple[list[float], list[bool]]:
    """Command ``voltage`` once per received sample for ``samples`` samples; the positions, m,
    and whether the device's output was enabled at each.

    Counted in samples, not seconds: a test process starved of the CPU may answer late, and
    a fixed time would then cover too few samples for the step to show.
    """
    positions: list[float] = []
    enabled: list[bool] = []
    for _ in range(samples):
        sample = host.sample()
        positions.append(RIG.position(sample.adc_code))
        enabled.append(sample.output_enabled)
        host.command(RIG.dac_code(voltage))
    return positions, enabled


# A watchdog far longer than any starvation of the test process: these tests prove the
# emulated plant tracks, and the 50 ms watchdog has tests of its own.
PATIENT_WATCHDOG = ("--watchdog", "600")


def check_tracks(host: Host) -> None:
    """At rest at 0 V; at 2 kV it extends by tens of micrometres (eq. 15, Table 1), and keeps
    creeping up while the output stays on (3 um from the quarter mark to the end, five LSBs).

    The device must run with :data:`PATIENT_WATCHDOG`: counted in samples, the step is the
    same however late the host answers, and the output stays on throughout.
    """
    rest, _ = drive(host, 0.0, 200)
    assert max(abs(p) for p in rest) < 2e-6
    extended, enabled = drive(host, 2000.0, 500)
    assert all(enabled)
    assert 20e-6 < extended[-1] < 200e-6
    assert extended[-1] > extended[len(extended) // 4]  # still moving up


def test_emulator_over_udp_tracks_a_step_and_drops_only_unconfirmed_commands() -> None:
    """It tracks; the only drops are the host session's first two commands (unconfirmed)."""
    with udp_emulator(*PATIENT_WATCHDOG) as (process, link):
        host = Host(link)
        check_tracks(host)
        assert host.last is not None
        assert host.last.peer_session == HOST_SESSION  # it echoes whom it obeys
        _, drops = exit_report(process)
    assert drops == {"unconfirmed_session": 2}


def test_emulator_over_a_pty_tracks_a_step() -> None:
    with emulator("serial", *PATIENT_WATCHDOG) as (_, path):
        link = SerialLink(path)
        try:
            check_tracks(Host(link))
        finally:
            link.close()


def test_emulator_samples_on_a_grid_for_its_host_before_any_command() -> None:
    """Samples go to --host from the start (a device's timer does not wait for a command),
    all of one boot session, sequence +1 each, on whole periods of device time."""
    with udp_emulator("--session", "123456") as (_, link):
        samples = Host(link).listen(50)
    assert {s.session for s in samples} == {123456}
    assert {s.peer_session for s in samples} == {0}  # it accepts no host yet
    assert [s.sequence - samples[0].sequence for s in samples] == list(range(50))
    times = [s.time_ns for s in samples]
    assert all(t % 1_000_000 == times[0] % 1_000_000 for t in times)


def test_emulator_refuses_commands_from_a_foreign_host() -> None:
    """Valid, in-session, in-sequence commands at 2 kV from another address are dropped as
    foreign_source; the output stays disabled; the host's own commands are obeyed."""
    with udp_emulator() as (process, link):
        host = Host(link)
        stranger = UdpLink(("127.0.0.1", 0), link.device)
        try:
            intruder = Host(stranger)  # the same session and peer the host uses
            intruder.device_session = host.listen(3)[-1].session
            for _ in range(20):
                intruder.command(RIG.dac_code(2000.0))
            host.drain()
            flags = [s.output_enabled for s in host.listen(20)]  # within the watchdog
        finally:
            stranger.close()
        assert not any(flags)
        host.answer_until(RIG.dac_code(100.0))  # the same commands from the host: obeyed
        _, drops = exit_report(process)
    assert drops == {"foreign_source": 20, "unconfirmed_session": 2}


def test_emulator_refuses_out_of_order_and_replayed_commands() -> None:
    """After 0 V (disabled): replays of the host's earlier 2 kV frames (the same bytes), an
    older sequence number, and a whole earlier host session are all refused; the output
    stays disabled and each is counted."""
    with udp_emulator() as (process, link):
        old_host = Host(link, session=HOST_SESSION)
        old_host.answer(5, RIG.dac_code(2000.0))
        old_frames = [old_host.command(RIG.dac_code(2000.0)) for _ in range(3)]
        host = Host(link, session=HOST_SESSION + 1)  # a restarted host: a newer session
        host.answer(5, RIG.dac_code(2000.0))
        recorded = [host.command(RIG.dac_code(2000.0)) for _ in range(3)]
        host.answer(5, RIG.zero_code, enabled=False)
        host.drain()
        assert not host.sample().output_enabled
        for command in recorded:  # replayed: the same bytes again
            link.send(command)
        link.send(
            Command(
                RIG.dac_code(2000.0),
                host.sequence - 10,
                0,
                session=host.session,
                peer_session=host.device_session,
            )
        )
        for command in old_frames:  # the earlier host's
            link.send(command)
        host.drain()
        assert not any(s.output_enabled for s in host.listen(20))  # within the watchdog
        _, drops = exit_report(process)
    assert drops == {"unconfirmed_session": 4, "out_of_order": 4, "stale_session": 3}


def test_emulator_refuses_a_command_above_its_ceiling_and_drives_zero_volts() -> None:
    """The default ceiling is the code of 4.0 kV under the paper's scaling: that code is
    applied, one above it is refused (above_ceiling) and the output drops at once."""
    ceiling = RIG.dac_code(4000.0)
    assert default_dac_ceiling() == ceiling
    with udp_emulator() as (process, link):
        host = Host(link)
        host.answer_until(ceiling)
        host.command(ceiling)
        host.command(ceiling + 1)
        host.drain()
        refused = host.sample()  # long before the watchdog could have acted
        host.command(RIG.dac_top)
        host.drain()
        flags = [s.output_enabled for s in host.listen(10)]
        line, drops = exit_report(process)
    assert not refused.output_enabled
    assert not any(flags)
    assert drops == {"unconfirmed_session": 2, "above_ceiling": 2}
    assert f"last command: dac_code {ceiling}, output enabled" in line


def test_emulator_refuses_commands_meant_for_another_boot() -> None:
    """peer_session must be this boot's session: commands for an earlier (or no) boot, as a
    host that has not heard the rebooted device sends them, are wrong_session."""
    with udp_emulator("--session", "5000") as (process, link):
        host = Host(link)
        host.listen(3)
        for peer in (4999, 0, 5001):
            host.answer(5, RIG.dac_code(2000.0), peer=peer)
        host.drain()
        assert not any(s.output_enabled for s in host.listen(5))
        assert host.device_session == 5000
        host.answer_until(RIG.dac_code(2000.0))  # addressed to this boot: obeyed
        _, drops = exit_report(process)
    assert drops == {"wrong_session": 15, "unconfirmed_session": 2}


def test_emulator_drives_zero_volts_when_commands_stop() -> None:
    """Its watchdog: once the host's commands stop, the output falls by the watchdog, not
    before ``--watchdog`` s after the last command was sent (one machine clock for both), and
    the samples then say so. Waits on the samples, not on a time: a busy machine only delays."""
    watchdog = 0.05
    with emulator("serial", "--watchdog", str(watchdog)) as (process, path):
        link = SerialLink(path)
        try:
            host = Host(link)
            host.answer_until(RIG.dac_code(2000.0))
            host.answer(20, RIG.dac_code(2000.0))
            # up to date with the device: a host starved past the watchdog between two
            # commands leaves samples of that earlier fall queued, and one of them would end
            # the wait before the fall under test; count only a sample taken a watchdog after
            # the last command
            host.drain()
            now = host.sample()
            last = host.command(RIG.dac_code(2000.0))  # stamped as it was sent
            after = now.time_ns + round(watchdog * 1e9)  # the device's clock
            off = next(
                (
                    s
                    for _ in range(5000)
                    if not (s := host.sample()).output_enabled and s.time_ns > after
                ),
                None,
            )
        finally:
            link.close()
        lines = exit_output(process)
    assert off is not None, "the output stayed on for 5000 samples without a command"
    offs = [line.split() for line in lines if line.startswith("output 0 V at ")]
    assert offs, lines
    off_ns, cause = int(offs[-1][4]), offs[-1][-1]
    assert cause == "watchdog"
    assert off_ns - last.time_ns >= watchdog * 1e9  # the output stayed on until then


def test_emulator_link_is_replaced_by_a_restarted_emulator(tmp_path: Path) -> None:
    """--link: the path is a symlink to the pty; a second emulator takes the path over in one
    step; the first, exiting, leaves the second's link alone; the second removes its own."""
    path = tmp_path / "rig"
    with emulator("serial", "--link", str(path)) as (first, shown):
        assert shown == str(path)
        first_pty = os.readlink(path)
        with emulator("serial", "--link", str(path)) as (second, _):
            second_pty = os.readlink(path)
            assert second_pty != first_pty
            exit_report(first)
            assert os.readlink(path) == second_pty
            link = SerialLink(str(path))
            try:
                assert Host(link).listen(3)
            finally:
                link.close()
            exit_report(second)
    assert not path.exists()
    assert not path.is_symlink()


# a flooder: junk datagrams at an address as fast as one process can send them, for a while
FLOOD = """
import os, socket, sys, time
host, port = sys.argv[1].rsplit(":", 1)
end = time.monotonic() + float(sys.argv[2])
junk = [os.urandom(32) for _ in range(64)]
sock = socket.socket(socket.AF_INET, socket.SOCK_DGRAM)
sent = 0
print("flooding", flush=True)
while time.monotonic() < end:
    for datagram in junk:
        try:
            sock.sendto(datagram, (host, int(port)))
            sent += 1
        except OSError:
            pass
print(sent, flush=True)
"""


@pytest.mark.wallclock  # the sample rate it asserts is a rate on the machine's clock
def test_a_junk_flood_starves_neither_the_emulators_samples_nor_its_watchdog(
    capsys: pytest.CaptureFixture[str],
) -> None:
    """While another process floods its port with junk, the emulator keeps sampling and its
    watchdog still drops the output once the host's commands stop: it reads a bounded number
    of datagrams per wake-up. The junk is counted (foreign_source)."""
    seconds = 1.0
    with udp_emulator() as (process, link):
        host = Host(link)
        host.answer_until(RIG.dac_code(2000.0))
        address = "{}:{}".format(*link.device)
        flooder = subprocess.Popen(
            [sys.executable, "-c", FLOOD, address, str(seconds)], stdout=subprocess.PIPE, text=True
        )
        assert flooder.stdout is not None
        assert flooder.stdout.readline().strip() == "flooding"
        started = time.monotonic()
        # the host's commands get through the flood (the output on again), then stop
        host.answer_until(RIG.dac_code(2000.0))
        samples = []
        while time.monotonic() - started < 0.8 * seconds:
            samples.append(host.sample())
        elapsed = time.monotonic() - started
        sent = int(flooder.stdout.readline())
        flooder.wait(timeout=10)
        _, drops = exit_report(process)
    flags = [s.output_enabled for s in samples]
    with capsys.disabled():
        print(
            f"\njunk flood of {sent / seconds:,.0f} datagrams/s: {len(samples)} samples in "
            f"{elapsed:.2f} s, {drops.get('foreign_source', 0)} datagrams counted"
        )
    assert len(samples) >= 0.5 * elapsed * 1000  # half the sample rate, on a busy machine
    assert not flags[-1]  # the watchdog fired during the flood
    assert 0 < drops["foreign_source"] <= sent


FUZZED = 2500


@pytest.mark.parametrize("backend", ["udp", "serial"])
def test_thousands_of_valid_crc_frames_from_its_host_are_all_counted_and_survived(
    backend: str, capsys: pytest.CaptureFixture[str]
) -> None:
    """Frames with a valid CRC and extreme fields (rigkit.fuzz), from the host's own
    address or on its port: each is applied or dropped and counted by reason (over UDP, but for
    those the kernel itself dropped), and the emulator still obeys its host afterwards."""
    if backend == "udp":
        host_socket = socket.socket(socket.AF_INET, socket.SOCK_DGRAM)
        host_socket.bind(("127.0.0.1", 0))
        host = "{}:{}".format(*host_socket.getsockname())
        context = emulator("udp", "--bind", "127.0.0.1:0", "--host", host)
    else:
        context = emulator("serial")
    with context as (process, address):
        if backend == "udp":
            name, _, port = address.rpartition(":")
            device = (name, int(port))
            host_socket.connect(device)
            # the host's own socket, for its own samples and commands afterwards
            link: DeviceLink = _Connected(host_socket)
            put = host_socket.send
        else:
            link = SerialLink(address)
            port_fd = os.open(address, os.O_WRONLY | os.O_NOCTTY)

            def put(frame: bytes) -> int:
                return os.write(port_fd, slip_encode(frame))

        try:
            host = Host(link)
            host.answer_until(RIG.dac_code(100.0))  # its session adopted: fuzz behind that too
            frames = extreme_frames(FUZZED, seed=11, sessions=(host.device_session, HOST_SESSION))
            for k, frame in enumerate(frames):
                put(frame)
                if k % 16 == 15:
                    host.drain()  # its samples, read as they come
            host.answer_until(RIG.dac_code(2000.0))
            # the host's last command read before the emulator stops: stopped at once, a late
            # emulator may leave it unread and uncounted, and the count below would not add up
            host.drain()
            lost = udp_kernel_drops(device[1]) if backend == "udp" else 0
            line, drops = exit_report(process)
        finally:
            link.close()
            if backend == "serial":
                os.close(port_fd)
    applied = int(line.split(" samples, ")[1].split(" commands")[0])
    with capsys.disabled():
        print(f"\n{FUZZED} fuzzed frames into the emulator over {backend}: dropped {drops}")
    assert applied + sum(drops.values()) + lost == FUZZED + host.sequence
    assert {"version", "magic", "wrong_session", "stale_session", "out_of_order"} <= set(drops)


class _Connected:
    """A host link on a connected UDP socket (as :class:`UdpLink`, which cannot send raw
    bytes): samples through the real :class:`SampleReceiver`."""

    def __init__(self, sock: socket.socket) -> None:
        self.sock = sock
        self.receiver = SampleReceiver()

    @property
    def drops(self) -> DropCounts:
        return self.receiver.drops

    def send(self, command: Command) -> None:
        self.sock.send(encode_command(command))

    def receive(self, timeout: float) -> Sample | None:
        deadline = time.monotonic() + timeout
        while select.select([self.sock], [], [], max(0.0, deadline - time.monotonic()))[0]:
            sample = self.receiver.receive(self.sock.recv(64))
            if sample is not None:
                return sample
        return None

    def close(self) -> None:
        self.sock.close()


def test_emulator_over_a_pty_without_link_makes_no_file(tmp_path: Path) -> None:
    """Without --link it prints the pty itself and leaves the working directory alone."""
    process = subprocess.Popen(
        [sys.executable, "-m", "dea_hardware.device_emulator", "serial"],
        stdout=subprocess.PIPE,
        text=True,
        cwd=tmp_path,
    )
    try:
        assert process.stdout is not None
        assert process.stdout.readline().split()[1].startswith("/dev/pts/")
    finally:
        process.terminate()
        process.wait(timeout=10)
    assert list(tmp_path.iterdir()) == []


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


@pytest.mark.parametrize(
    ("args", "reason"),
    [
        (("--dac-ceiling", "70000"), "a DAC code is 0-65535"),
        (("--session", "0"), "0 means none"),
    ],
)
def test_emulator_refuses_bad_options_with_the_reason(args: tuple[str, ...], reason: str) -> None:
    refused = subprocess.run(
        [sys.executable, "-m", "dea_hardware.device_emulator", "udp", *args],
        capture_output=True,
        text=True,
        timeout=30,
        check=False,
    )
    assert refused.returncode == 2
    assert reason in refused.stderr


# -- the rig behind the DAC, in process ---------------------------------------------------------


def command_frame(code: int, sequence: int, *, enabled: bool = True, device: int = 9) -> bytes:
    return encode_command(
        Command(
            code, sequence, 0, output_enabled=enabled, session=HOST_SESSION, peer_session=device
        )
    )


def test_disabled_drives_the_dac_code_of_zero_volts_on_a_bipolar_dac() -> None:
    """On a -10..10 V DAC code 0 is -10 kV: "disabled" and the watchdog drive the code of 0 V."""
    bipolar = RigScaling(dac_min_volts=-10.0, dac_max_volts=10.0)
    assert bipolar.dac_voltage(0) == -10_000.0
    rig = Rig(bipolar, watchdog=0.05, session=9, dac_ceiling=bipolar.dac_code(4000.0))
    assert rig.dac_code == bipolar.zero_code  # at boot
    one_code = bipolar.dac_voltage(1) - bipolar.dac_voltage(0)
    assert abs(rig.voltage) < one_code
    for sequence in range(1, 4):  # the third adopts the host's session
        rig.command(command_frame(bipolar.dac_code(2000.0), sequence), now=1.0)
    assert rig.voltage == pytest.approx(2000.0, abs=one_code)
    rig.command(command_frame(0, 4, enabled=False), now=1.01)
    assert rig.dac_code == bipolar.zero_code
    assert abs(rig.voltage) < one_code
    rig.command(command_frame(bipolar.dac_code(2000.0), 5), now=1.02)
    rig.advance(1.2)  # no command for longer than the watchdog
    assert rig.dac_code == bipolar.zero_code
    assert not rig.output_enabled


def test_a_ceiling_below_the_code_of_zero_volts_is_refused() -> None:
    bipolar = RigScaling(dac_min_volts=-10.0, dac_max_volts=10.0)
    with pytest.raises(ValueError, match="the DAC ceiling must be a code from that of 0 V"):
        Rig(bipolar, dac_ceiling=100)
