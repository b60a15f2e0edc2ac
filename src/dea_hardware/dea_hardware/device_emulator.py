"""``python -m dea_hardware.device_emulator``: a stand-in for the rig's real-time I/O device.

The only fake in the driver's tests, because the physical rig cannot exist here; it speaks the
real wire protocols (:mod:`dea_hardware.wire`) over a real UDP socket or a real
pseudo-terminal, and behaves like the rig: the DAC code it receives sets the amplifier's output
(:mod:`dea_hardware.scaling`), the paper's model (:class:`dea_plant_sim.plant.DeaPlant`, eq. 15
with Table 1) moves, and the laser's reading goes back as the ADC code, quantised by the
scaling's 16-bit ADC. It holds the last command (a device does not know about timeouts: the
driver's safety layer does) and drives 0 V while a command's output-enable flag is clear.

Usage::

    python -m dea_hardware.device_emulator udp --bind 127.0.0.1:0 --host 127.0.0.1:9000
    python -m dea_hardware.device_emulator serial        # opens a pty, prints its path

It prints one line ``udp <host>:<port>`` or ``serial <path>`` once it is ready, then samples at
``--rate`` Hz until SIGINT or SIGTERM, and prints what it received and dropped at exit.
"""

from __future__ import annotations

import argparse
import contextlib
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

    def __init__(self, scaling: RigScaling | None = None) -> None:
        """The plant at rest, output disabled."""
        self.scaling = scaling or RigScaling()
        self.plant = DeaPlant(max_voltage=self.scaling.dac_voltage(self.scaling.dac_top))
        self.voltage = 0.0
        self.drops = DropCounts()
        self.commands = 0
        self._sequence = 0
        self._start = time.monotonic_ns()

    def command(self, frame: bytes) -> None:
        """Apply a command frame (a bad one is dropped and counted)."""
        try:
            command: Command = decode_command(frame)
        except FrameError as error:
            self.drops.add(error.reason)
            return
        self.commands += 1
        enabled = command.output_enabled
        self.voltage = self.scaling.dac_voltage(command.dac_code) if enabled else 0.0

    def sample(self, dt: float) -> bytes:
        """Advance the plant ``dt`` s under the applied voltage; the sample frame."""
        self.plant.step(self.voltage, dt)
        code = self.scaling.adc_code(self.plant.measure())
        self._sequence = (self._sequence + 1) & 0xFFFFFFFF
        return encode_sample(
            Sample(
                adc_code=code,
                sequence=self._sequence,
                time_ns=time.monotonic_ns() - self._start,
                output_enabled=self.voltage > 0.0,
                adc_rail=self.scaling.at_rail(code),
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
    """Sample every 1/``rate`` s; apply the commands that arrive in between."""
    period = 1.0 / rate
    last = next_tick = time.monotonic()
    while not stop():
        timeout = max(0.0, next_tick - time.monotonic())
        ready, _, _ = select.select([readable], [], [], timeout)
        if ready:
            for frame in read():
                rig.command(frame)
        now = time.monotonic()
        if now >= next_tick:
            write(rig.sample(now - last))
            last = now
            next_tick += period
            if next_tick < now:  # fell behind (a busy machine): skip, do not burst
                next_tick = now + period


def main(argv: Sequence[str] | None = None) -> int:
    """Entry point."""
    parser = argparse.ArgumentParser(prog="device_emulator", description=__doc__.split("\n")[0])
    parser.add_argument("link", choices=("udp", "serial"))
    parser.add_argument("--bind", default="127.0.0.1:0", help="udp: local address:port")
    parser.add_argument("--host", default="127.0.0.1:9000", help="udp: the driver's address:port")
    parser.add_argument("--rate", type=float, default=1000.0, help="samples per second")
    args = parser.parse_args(argv)
    stopping = {"now": False}

    def request_stop(_signum: int, _frame: object) -> None:
        stopping["now"] = True

    signal.signal(signal.SIGINT, request_stop)
    signal.signal(signal.SIGTERM, request_stop)
    rig = Rig()
    if args.link == "udp":
        sock = socket.socket(socket.AF_INET, socket.SOCK_DGRAM)
        sock.bind(_address(args.bind))
        sock.setblocking(False)
        host = _address(args.host)
        name = "{}:{}".format(*sock.getsockname()[:2])
        print(f"udp {name}", flush=True)

        def read_udp() -> list[bytes]:
            frames = []
            while True:
                try:
                    frames.append(sock.recv(4 * FRAME_SIZE))
                except (BlockingIOError, ConnectionRefusedError):
                    return frames

        def write_udp(frame: bytes) -> None:
            # the driver may not listen (yet): a device just keeps sampling
            with contextlib.suppress(OSError):
                sock.sendto(frame, host)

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
    print(f"device_emulator done: {rig.commands} commands, dropped: {drops}", flush=True)
    return 0


if __name__ == "__main__":
    sys.exit(main())
