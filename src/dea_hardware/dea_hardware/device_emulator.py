"""``python -m dea_hardware.device_emulator``: a stand-in for the rig's real-time I/O device.

The only fake in the driver's tests, because the physical rig cannot exist here; it speaks the
real wire protocol (:mod:`dea_hardware.wire`) over a real UDP socket or a real pseudo-terminal,
and behaves like the rig: the DAC code it receives sets the amplifier's output
(:mod:`dea_hardware.scaling`), the paper's model (:class:`dea_plant_sim.plant.DeaPlant`, eq. 15
with Table 1) moves, and the laser's reading goes back as the ADC code, quantised by the
scaling's 16-bit ADC.

It is also the reference implementation of the device contract in the package README, the
rules a firmware must keep: commands only from the configured host (``--host``), only for this
boot (``peer_session``), only in session and in sequence (:class:`~dea_hardware.wire.
CommandReceiver`); a DAC code above the device's own ceiling (``--dac-ceiling``) refused and 0 V
at once; the DAC code of 0 V while the output-enable flag is clear, and when no valid command
has come for ``--watchdog`` s (the host or the link died: only the device can then discharge
the actuator). Every dropped frame is counted by reason and printed at exit.

Usage::

    python -m dea_hardware.device_emulator udp --bind 127.0.0.1:50002 --host 127.0.0.1:50001
    python -m dea_hardware.device_emulator serial --link /tmp/dea_rig   # opens a pty

It prints one line ``udp <host>:<port>`` or ``serial <path>`` once it is ready, then samples at
``--rate`` Hz until SIGINT or SIGTERM; it prints ``host session N adopted`` whenever it starts
obeying a host session, ``output driven`` the first time a command drives the output above 0 V,
and what it received and dropped at exit. Its boot
session (``--session``, by default the wall clock in ms modulo 2^32, so that a restarted
emulator is newer, as a firmware's boot counter is) is printed at exit.
"""

from __future__ import annotations

import argparse
import contextlib
import math
import os
import select
import signal
import socket
import sys
import time
import tty
from collections.abc import Callable, Sequence

from dea_hardware.scaling import RigScaling
from dea_hardware.wire import (
    FRAME_SIZE,
    NO_SESSION,
    Command,
    CommandReceiver,
    DropCounts,
    DropReason,
    Sample,
    SlipDecoder,
    encode_sample,
    next_session,
    slip_encode,
)
from dea_interfaces.blas_threads import limit_blas_threads
from dea_interfaces.contract import DEFAULT_MAX_VOLTAGE
from dea_plant_sim.plant import DeaPlant

DEFAULT_HOST = "127.0.0.1:50001"  # the driver's default udp.local_address:udp.local_port
# datagrams read per wake-up: a flood of junk must not keep the sample timer from firing
MAX_READS_PER_WAKE = 64


def default_dac_ceiling(scaling: RigScaling | None = None) -> int:
    """The DAC code of the paper's 4.0 kV under ``scaling`` (the paper's rig by default)."""
    return (scaling or RigScaling()).dac_code(DEFAULT_MAX_VOLTAGE)


class Rig:
    """The plant behind the DAC and the ADC: commands in, samples out."""

    def __init__(
        self,
        scaling: RigScaling | None = None,
        watchdog: float = 0.05,
        session: int | None = None,
        dac_ceiling: int | None = None,
    ) -> None:
        """The plant at rest, output disabled (the DAC at the code of 0 V).

        0 V after ``watchdog`` s without a valid command; ``session`` is this boot's (default:
        the wall clock in ms); commands above ``dac_ceiling`` (default: the code of 4.0 kV)
        are refused.
        """
        self.scaling = scaling or RigScaling()
        self.watchdog = watchdog
        ceiling = default_dac_ceiling(self.scaling) if dac_ceiling is None else dac_ceiling
        if not self.scaling.zero_code <= ceiling <= self.scaling.dac_top:
            msg = (
                f"the DAC ceiling must be a code from that of 0 V ({self.scaling.zero_code}) to "
                f"{self.scaling.dac_top}, got {ceiling}"
            )
            raise ValueError(msg)
        self.dac_ceiling = ceiling
        if session is None:
            session = next_session(NO_SESSION, time.time_ns() // 1_000_000)
        self.receiver = CommandReceiver(session)
        self._command_time = -math.inf
        self._time: float | None = None  # s, monotonic, the instant the plant is at
        self.plant = DeaPlant(max_voltage=self.scaling.max_voltage)
        self.dac_code = self.scaling.zero_code  # what the DAC outputs
        self.output_enabled = False
        self.ever_driven = False  # a command has driven the output above 0 V since boot
        self.commands = 0  # applied
        self.samples = 0
        self.last_command: Command | None = None  # the last one applied
        self.skipped = 0  # sample ticks this process slept through
        self._sequence = 0
        self._start = time.monotonic()

    @property
    def session(self) -> int:
        """The session of this boot (the frames it sends carry it)."""
        return self.receiver.session

    @property
    def drops(self) -> DropCounts:
        """Command frames dropped, by reason."""
        return self.receiver.drops

    @property
    def voltage(self) -> float:
        """V across the DEA: the DAC code's, through the amplifier."""
        return self.scaling.dac_voltage(self.dac_code)

    def _drive_zero(self) -> None:
        self.dac_code = self.scaling.zero_code
        self.output_enabled = False

    def advance(self, now: float) -> None:
        """Move the plant to ``now`` (monotonic s) under the voltage applied so far."""
        if self._time is not None and now > self._time:
            if now - self._command_time > self.watchdog:
                self._drive_zero()
            self.plant.step(self.voltage, now - self._time)
        self._time = now if self._time is None else max(self._time, now)

    @property
    def output_on(self) -> bool:
        """Whether the amplifier is driven above 0 V."""
        return self.output_enabled and self.dac_code != self.scaling.zero_code

    @property
    def watchdog_deadline(self) -> float:
        """When the watchdog drives 0 V if no valid command comes (inf: the output is off)."""
        return self._command_time + self.watchdog if self.output_enabled else math.inf

    def command(self, frame: bytes, now: float) -> None:
        """Apply a command frame from ``now`` on (a bad one is dropped and counted)."""
        command = self.receiver.receive(frame)
        if command is None:
            return
        self.advance(now)  # the old voltage up to the instant the new one arrives
        if command.output_enabled and command.dac_code > self.dac_ceiling:
            # the host's limits failed (a wrong scaling, a bug): discharge, and do not count
            # it as a command, so the watchdog keeps running
            self.drops.add(DropReason.ABOVE_CEILING)
            self._drive_zero()
            return
        self.commands += 1
        self.last_command = command
        self._command_time = now
        if command.output_enabled:
            self.dac_code, self.output_enabled = command.dac_code, True
            self.ever_driven = self.ever_driven or command.dac_code > self.scaling.zero_code
        else:
            self._drive_zero()

    def sample(self, now: float) -> bytes:
        """The sample frame of the plant at ``now``."""
        self.advance(now)
        self.samples += 1
        code = self.scaling.adc_code(self.plant.measure())
        self._sequence = (self._sequence + 1) & 0xFFFFFFFF
        return encode_sample(
            Sample(
                adc_code=code,
                sequence=self._sequence,
                time_ns=round((now - self._start) * 1e9),
                output_enabled=self.output_enabled,
                adc_rail=self.scaling.at_rail(code),
                session=self.session,
                peer_session=self.receiver.host_session,
            )
        )


def _address(text: str) -> tuple[str, int]:
    host, _, port = text.rpartition(":")
    return host, int(port)


def run(
    rig: Rig,
    rate: float,
    readable: int,
    read: Callable[[], list[bytes]],
    write: Callable[[bytes], None],
    stop: Callable[[], bool],
) -> None:
    """Sample every 1/``rate`` s; apply the commands that arrive in between.

    A device samples on a hardware timer: every sample is taken at an exact multiple of the
    period. This process can wake late (a busy machine); it then takes the sample as of the
    newest tick that is due (the plant is advanced to that instant, and the frame carries it)
    and drops the ticks it slept through, rather than sending a burst of samples a few
    microseconds apart that no timer would produce.
    """
    period = 1.0 / rate
    next_tick = time.monotonic()
    while not stop():
        # the watchdog is a timer of its own, as on a device: 0 V when it runs out, not at the
        # next sample tick
        wake = min(next_tick, rig.watchdog_deadline)
        ready, _, _ = select.select([readable], [], [], max(0.0, wake - time.monotonic()))
        now = time.monotonic()
        on = rig.output_on
        tripped = now > rig.watchdog_deadline
        if tripped:
            rig.advance(now)
        if now >= next_tick:
            tick = next_tick + math.floor((now - next_tick) / period) * period
            rig.skipped += round((tick - next_tick) / period)
            write(rig.sample(tick))
            next_tick = tick + period
        if ready:
            adopted, driven = rig.receiver.hosts.adopted, rig.ever_driven
            frames = read()
            # every frame read had come by now (not by the wake-up: a frame can come while
            # this process writes the sample, and its watchdog runs from when it came)
            now = time.monotonic()
            for frame in frames:
                rig.command(frame, now)
            # events a log (or a benchmark timing a reboot) can follow
            if rig.receiver.hosts.adopted != adopted:
                print(f"host session {rig.receiver.host_session} adopted", flush=True)
            if rig.ever_driven and not driven:
                print("output driven", flush=True)
        if on != rig.output_on:
            # the instants the output left and reached 0 V, on the machine's monotonic clock
            # (what a benchmark of the kill -9 trials measures against)
            if rig.output_on:
                print(f"output on at {round(now * 1e9)} ns", flush=True)
            else:
                cause = "watchdog" if tripped else "command"
                print(f"output 0 V at {round(now * 1e9)} ns by the {cause}", flush=True)


def _serve_udp(rig: Rig, args: argparse.Namespace, stop: Callable[[], bool]) -> int:
    """The device on a UDP socket: commands from ``--host`` only, samples to it."""
    sock = socket.socket(socket.AF_INET, socket.SOCK_DGRAM)
    try:
        sock.bind(_address(args.bind))
    except (OSError, ValueError) as error:
        print(f"device_emulator: cannot bind {args.bind}: {error}", file=sys.stderr)
        return 2
    sock.setblocking(False)
    host = _address(args.host)
    print("udp {}:{}".format(*sock.getsockname()[:2]), flush=True)

    def read_udp() -> list[bytes]:
        frames: list[bytes] = []
        for _ in range(MAX_READS_PER_WAKE):
            try:
                frame, source = sock.recvfrom(4 * FRAME_SIZE)
            except (BlockingIOError, ConnectionRefusedError):
                break
            # the host is configured, never learnt: "whoever wrote last" would hand the
            # amplifier to anyone who can send a datagram
            if (str(source[0]), int(source[1])) != host:
                rig.drops.add(DropReason.FOREIGN_SOURCE)
            else:
                frames.append(frame)
        return frames

    def write_udp(frame: bytes) -> None:
        # the driver may not listen (yet): a device just keeps sampling
        with contextlib.suppress(OSError):
            sock.sendto(frame, host)

    run(rig, args.rate, sock.fileno(), read_udp, write_udp, stop)
    sock.close()
    return 0


def _link(path: str, target: str) -> None:
    """Point the symlink ``path`` at ``target``, replacing any old one in one step.

    As a USB device re-enumerates under the same name, a restarted emulator is found where
    the driver's ``serial.port`` points; a driver never sees a missing or half-made link.
    """
    temporary = f"{path}.{os.getpid()}.tmp"
    with contextlib.suppress(FileNotFoundError):
        os.unlink(temporary)
    os.symlink(target, temporary)
    os.replace(temporary, path)


def _serve_serial(rig: Rig, args: argparse.Namespace, stop: Callable[[], bool]) -> int:
    """The device on a pty (``--link``: also at a fixed path)."""
    master, slave = os.openpty()
    tty.setraw(slave)
    pty = os.ttyname(slave)
    if args.link_path:
        try:
            _link(args.link_path, pty)
        except OSError as error:
            print(f"device_emulator: cannot link {args.link_path}: {error}", file=sys.stderr)
            return 2
    print(f"serial {args.link_path or pty}", flush=True)
    decoder = SlipDecoder()
    os.set_blocking(master, False)

    def read_serial() -> list[bytes]:
        before = decoder.bad_frames
        try:
            frames = decoder.feed(os.read(master, 4096))  # one read per wake-up: bounded
        except (BlockingIOError, OSError):
            frames = []
        for _ in range(decoder.bad_frames - before):
            rig.drops.add(DropReason.FRAMING)
        return frames

    def write_serial(frame: bytes) -> None:
        # nobody reads the port: the sample is lost, as on a real UART
        with contextlib.suppress(OSError):
            os.write(master, slip_encode(frame))

    try:
        run(rig, args.rate, master, read_serial, write_serial, stop)
    finally:
        if args.link_path:
            # only our own link: a newer emulator may have replaced it already
            with contextlib.suppress(OSError):
                if os.readlink(args.link_path) == pty:
                    os.unlink(args.link_path)
        os.close(master)
        os.close(slave)
    return 0


def _code(text: str) -> int:
    code = int(text, 0)
    if not 0 <= code <= 0xFFFF:
        msg = f"a DAC code is 0-65535, got {code}"
        raise argparse.ArgumentTypeError(msg)
    return code


def _session(text: str) -> int:
    session = int(text, 0)
    if not 0 < session <= 0xFFFFFFFF:
        msg = f"a session is 1 to 2^32-1 (0 means none), got {session}"
        raise argparse.ArgumentTypeError(msg)
    return session


def _parser() -> argparse.ArgumentParser:
    parser = argparse.ArgumentParser(prog="device_emulator", description=__doc__.split("\n")[0])
    parser.add_argument("transport", metavar="link", choices=("udp", "serial"))
    parser.add_argument(
        "--bind",
        default="127.0.0.1:50002",
        help="udp: local address:port (the driver's udp.device_*; port 0: any free port)",
    )
    parser.add_argument(
        "--host",
        default=DEFAULT_HOST,
        help="udp: the driver's address:port, the only sender whose commands are applied and "
        f"where samples go (default {DEFAULT_HOST}, the driver's default)",
    )
    parser.add_argument(
        "--link",
        dest="link_path",
        metavar="PATH",
        help="serial: also make PATH a symlink to the pty (replaced in one step), so that a "
        "restarted emulator is found at the same path",
    )
    parser.add_argument("--rate", type=float, default=1000.0, help="samples per second")
    parser.add_argument(
        "--watchdog",
        type=float,
        default=0.05,
        help="s without a valid command after which the device drives 0 V",
    )
    parser.add_argument(
        "--dac-ceiling",
        type=_code,
        default=default_dac_ceiling(),
        help="the highest DAC code the device applies; a command above it is refused and the "
        f"device drives 0 V (default {default_dac_ceiling()}: {DEFAULT_MAX_VOLTAGE:g} V under "
        "the paper's scaling)",
    )
    parser.add_argument(
        "--session",
        type=_session,
        help="this boot's session (default: the wall clock in ms modulo 2^32; a firmware "
        "uses a boot counter that only grows)",
    )
    parser.add_argument(
        "--realtime-priority",
        type=int,
        default=0,
        help="1-99: sample under SCHED_FIFO (a real device has a timer of its own; on a busy "
        "machine this process does not); 0 = leave the scheduler alone",
    )
    return parser


def _summary(rig: Rig) -> str:
    """The line the emulator prints when it stops: what it did and dropped."""
    drops = ", ".join(f"{r.value} {n}" for r, n in rig.drops.by_reason.items()) or "none"
    last = rig.last_command
    state = (
        "none"
        if last is None
        else (
            f"dac_code {last.dac_code}, output {'enabled' if last.output_enabled else 'disabled'}"
        )
    )
    return (
        f"device_emulator done: session {rig.session}, {rig.samples} samples, "
        f"{rig.commands} commands, {rig.skipped} sample ticks skipped, "
        f"dropped: {drops}; last command: {state}"
    )


def main(argv: Sequence[str] | None = None) -> int:
    """Entry point."""
    args = _parser().parse_args(argv)
    limit_blas_threads()  # it steps the plant every sample, as plant_sim does
    try:
        rig = Rig(watchdog=args.watchdog, session=args.session, dac_ceiling=args.dac_ceiling)
        if args.transport == "udp":
            _address(args.host)
    except ValueError as error:
        print(f"device_emulator: {error}", file=sys.stderr)
        return 2
    if args.realtime_priority:
        try:
            os.sched_setscheduler(0, os.SCHED_FIFO, os.sched_param(args.realtime_priority))
        except (OSError, ValueError) as error:
            print(f"device_emulator: no SCHED_FIFO ({error}); running without", file=sys.stderr)
    stopping = {"now": False}

    def request_stop(_signum: int, _frame: object) -> None:
        stopping["now"] = True

    signal.signal(signal.SIGINT, request_stop)
    signal.signal(signal.SIGTERM, request_stop)
    serve = _serve_udp if args.transport == "udp" else _serve_serial
    status = serve(rig, args, lambda: stopping["now"])
    if status != 0:
        return status
    print(_summary(rig), flush=True)
    return 0


if __name__ == "__main__":
    sys.exit(main())
