"""The device emulator (``dea_hardware device_emulator``) as a process of its own.

The emulator prints one line once it is ready, ``<backend> <address>`` (``udp host:port``, or
``serial`` and the pty's path or its ``--link``), and a last line when it stops,
``device_emulator done: ... dropped: <reason> <count>, ...; last command: ...``.
"""

from __future__ import annotations

import re
import subprocess
from collections.abc import Iterator
from contextlib import contextmanager
from pathlib import Path

from dea_controller.experiments.processes import find_executable

REPORT_PREFIX = "device_emulator done"
_DROPS = re.compile(r"dropped: (.*?);")


class EmulatorError(RuntimeError):
    """The emulator did not start, or did not stop with its report."""


def start_emulator(
    backend: str, *args: str, cwd: Path | None = None
) -> tuple[subprocess.Popen[str], str]:
    """``device_emulator`` on ``backend`` with ``args``, once ready; and the address it printed.

    Its stderr goes to the same pipe as its stdout, so that a refusal is read with the rest.
    """
    process = subprocess.Popen(
        [str(find_executable("dea_hardware", "device_emulator")), backend, *args],
        stdout=subprocess.PIPE,
        stderr=subprocess.STDOUT,
        stdin=subprocess.DEVNULL,
        text=True,
        cwd=cwd,
    )
    assert process.stdout is not None  # stdout=PIPE
    ready = process.stdout.readline().split()
    if len(ready) != 2 or ready[0] != backend:
        process.kill()
        rest = process.communicate(timeout=10)[0]
        msg = f"device_emulator {backend} {' '.join(args)} did not start: {ready} {rest}"
        raise EmulatorError(msg)
    return process, ready[1]


@contextmanager
def emulator_process(backend: str, *args: str) -> Iterator[tuple[subprocess.Popen[str], str]]:
    """:func:`start_emulator`, stopped (SIGTERM) at the end."""
    process, address = start_emulator(backend, *args)
    try:
        yield process, address
    finally:
        process.terminate()
        process.wait(timeout=10)


def driver_params(backend: str, address: str, driver_port: int | None) -> dict[str, object]:
    """The hardware_driver parameters that reach an emulator at the ``address`` it printed.

    Over UDP the emulator answers only its ``--host``: ``driver_port`` is that port, which the
    driver binds.
    """
    if backend == "udp":
        host, _, port = address.rpartition(":")
        return {
            "backend": "udp",
            "udp.local_port": driver_port,
            "udp.device_address": host,
            "udp.device_port": int(port),
        }
    return {"backend": "serial", "serial.port": address}


def report_drops(output: str) -> dict[str, int]:
    """The drops by reason in the emulator's report, found in ``output``.

    {} if it dropped none, and {} if ``output`` has no report (an emulator that died says
    nothing): the caller that needs the report checks for it (:func:`exit_output`).
    """
    match = _DROPS.search(output)
    if match is None or match.group(1) == "none":
        return {}
    return {r: int(n) for r, n in (item.rsplit(" ", 1) for item in match.group(1).split(", "))}


def exit_output(process: subprocess.Popen[str]) -> list[str]:
    """SIGTERM; the lines the emulator printed after its address, the last its report."""
    process.terminate()
    out, _ = process.communicate(timeout=10)
    lines = out.strip().splitlines()
    if not lines or not lines[-1].startswith(REPORT_PREFIX):
        msg = f"device_emulator stopped without its report: {out[-1000:]!r}"
        raise EmulatorError(msg)
    return lines


def exit_report(process: subprocess.Popen[str]) -> tuple[str, dict[str, int]]:
    """SIGTERM; the emulator's report line and its drops by reason."""
    line = exit_output(process)[-1]
    return line, report_drops(line)
