"""``python -m dea_hardware.device_emulator``: a stand-in for the rig's real-time I/O device.

The only fake in the driver's tests, because the physical rig cannot exist here; it speaks the
real wire protocols (:mod:`dea_hardware.wire`) over a real UDP socket or a real
pseudo-terminal, and behaves like the rig: the DAC code it receives sets the amplifier's output
(:mod:`dea_hardware.scaling`), the paper's model (:class:`dea_plant_sim.plant.DeaPlant`, eq. 15
with Table 1) moves, and the laser's reading goes back as the ADC code, quantised by the
scaling's 16-bit ADC. It drives 0 V while a command's output-enable flag is clear, and, as the
package README asks of a real device, when no valid command has come for ``--watchdog`` s (the
host or the link died: only the device can then discharge the actuator).

Usage::

    python -m dea_hardware.device_emulator udp --bind 127.0.0.1:50002
    python -m dea_hardware.device_emulator serial        # opens a pty, prints its path

Over UDP it sends its samples to ``--host`` if given, else to the sender of the newest valid
command (the driver sends one every sample period even before any sample came).

It prints one line ``udp <host>:<port>`` or ``serial <path>`` once it is ready, then samples at
``--rate`` Hz until SIGINT or SIGTERM, and prints what it received and dropped at exit.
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
    Command,
    DropCounts,
    FrameError,
    Sample,
    SlipDecoder,
    decode_command,
    encode_sample,
    slip_encode,
)
from dea_plant_sim.plant import DeaPlant


class Rig:
    """The plant behind the DAC and the ADC: commands in, samples out."""

    def __init__(self, scaling: RigScaling | None = None, watchdog: float = 0.05) -> None:
        """The plant at rest, output disabled; 0 V after ``watchdog`` s without a command."""
        self.scaling = scaling or RigScaling()
        self.watchdog = watchdog
        self._command_time = -math.inf
        self._time: float | None = None  # s, monotonic, the instant the plant is at
        self.plant = DeaPlant(max_voltage=self.scaling.dac_voltage(self.scaling.dac_top))
        self.voltage = 0.0
        self.drops = DropCounts()
        self.commands = 0
        self.samples = 0
        self.last_command: Command | None = None
        self.skipped = 0  # sample ticks this process slept through
        self._sequence = 0
        self._start = time.monotonic()

    def advance(self, now: float) -> None:
        """Move the plant to ``now`` (monotonic s) under the voltage applied so far."""
        if self._time is not None and now > self._time:
            if now - self._command_time > self.watchdog:
                self.voltage = 0.0
            self.plant.step(self.voltage, now - self._time)
        self._time = now if self._time is None else max(self._time, now)

    def command(self, frame: bytes, now: float) -> None:
        """Apply a command frame from ``now`` on (a bad one is dropped and counted)."""
        try:
            command: Command = decode_command(frame)
        except FrameError as error:
            self.drops.add(error.reason)
            return
        self.advance(now)  # the old voltage up to the instant the new one arrives
        self.commands += 1
        self.last_command = command
        self._command_time = now
        enabled = command.output_enabled
        self.voltage = self.scaling.dac_voltage(command.dac_code) if enabled else 0.0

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
                output_enabled=self.voltage > 0.0,
                adc_rail=self.scaling.at_rail(code),
            )
        )


def _is_command(frame: bytes) -> bool:
    try:
        decode_command(frame)
    except FrameError:
        return False
    return True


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
        timeout = max(0.0, next_tick - time.monotonic())
        ready, _, _ = select.select([readable], [], [], timeout)
        now = time.monotonic()
        if now >= next_tick:
            tick = next_tick + math.floor((now - next_tick) / period) * period
            rig.skipped += round((tick - next_tick) / period)
            write(rig.sample(tick))
            next_tick = tick + period
        if ready:
            for frame in read():
                rig.command(frame, now)


def main(argv: Sequence[str] | None = None) -> int:
    """Entry point."""
    parser = argparse.ArgumentParser(prog="device_emulator", description=__doc__.split("\n")[0])
    parser.add_argument("link", choices=("udp", "serial"))
    parser.add_argument(
        "--bind",
        default="127.0.0.1:50002",
        help="udp: local address:port (the driver's udp.device_*; port 0: any free port)",
    )
    parser.add_argument(
        "--host",
        help="udp: the driver's address:port (default: whoever sent the newest valid command)",
    )
    parser.add_argument("--rate", type=float, default=1000.0, help="samples per second")
    parser.add_argument(
        "--watchdog",
        type=float,
        default=0.05,
        help="s without a valid command after which the device drives 0 V",
    )
    parser.add_argument(
        "--realtime-priority",
        type=int,
        default=0,
        help="1-99: sample under SCHED_FIFO (a real device has a timer of its own; on a busy "
        "machine this process does not); 0 = leave the scheduler alone",
    )
    args = parser.parse_args(argv)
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
    rig = Rig(watchdog=args.watchdog)
    if args.link == "udp":
        sock = socket.socket(socket.AF_INET, socket.SOCK_DGRAM)
        try:
            sock.bind(_address(args.bind))
        except (OSError, ValueError) as error:
            print(f"device_emulator: cannot bind {args.bind}: {error}", file=sys.stderr)
            return 2
        sock.setblocking(False)
        host = {"address": _address(args.host) if args.host else None}
        name = "{}:{}".format(*sock.getsockname()[:2])
        print(f"udp {name}", flush=True)

        def read_udp() -> list[bytes]:
            frames: list[bytes] = []
            while True:
                try:
                    frame, source = sock.recvfrom(4 * FRAME_SIZE)
                except (BlockingIOError, ConnectionRefusedError):
                    return frames
                frames.append(frame)
                if not args.host and _is_command(frame):
                    host["address"] = (str(source[0]), int(source[1]))

        def write_udp(frame: bytes) -> None:
            # the driver may not listen (yet): a device just keeps sampling
            if host["address"] is not None:
                with contextlib.suppress(OSError):
                    sock.sendto(frame, host["address"])

        run(rig, args.rate, sock.fileno(), read_udp, write_udp, lambda: stopping["now"])
        sock.close()
    else:
        master, slave = os.openpty()
        tty.setraw(slave)
        print(f"serial {os.ttyname(slave)}", flush=True)
        decoder = SlipDecoder()

        os.set_blocking(master, False)

        def read_serial() -> list[bytes]:
            try:
                return decoder.feed(os.read(master, 4096))
            except (BlockingIOError, OSError):
                return []

        def write_serial(frame: bytes) -> None:
            # nobody reads the port: the sample is lost, as on a real UART
            with contextlib.suppress(OSError):
                os.write(master, slip_encode(frame))

        run(rig, args.rate, master, read_serial, write_serial, lambda: stopping["now"])
        os.close(master)
        os.close(slave)
    drops = ", ".join(f"{r.value} {n}" for r, n in rig.drops.by_reason.items()) or "none"
    last = rig.last_command
    state = (
        "none"
        if last is None
        else (
            f"dac_code {last.dac_code}, output {'enabled' if last.output_enabled else 'disabled'}"
        )
    )
    print(
        f"device_emulator done: {rig.samples} samples, {rig.commands} commands, "
        f"{rig.skipped} sample ticks skipped, "
        f"dropped: {drops}; last command: {state}",
        flush=True,
    )
    return 0


if __name__ == "__main__":
    sys.exit(main())
