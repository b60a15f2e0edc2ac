"""A device that reboots under a running loop is followed, not locked out (wire protocol v2).

The loop is the real one (reference_generator, pbsmc_controller, hardware_driver) against the
device emulator, each its own process. The emulator is killed (-9, as a power cut) and started
again at the same address, or over serial at the same ``--link`` path (as a USB device comes
back under the same name): a new process is a new boot, with a newer session and its sequence
numbers starting again. The driver must adopt the new boot, count it, start again from 0 V and
publish displacement samples again within a second of the new emulator's ready line.
"""

from __future__ import annotations

import statistics
import time
from pathlib import Path

import pytest

from .hardware_harness import Seen, emulator, hardware_run, start_loop

START = 30.0  # s for a loop to come up on a busy machine
RESUME_BOUND = 1.0  # s from the ready line to the first displacement published again
REBOOTS = 3  # per backend


def tracking(seen: Seen, since: int) -> bool:
    """The driver applies a voltage again after message ``since`` of ``applied``."""
    return any(v > 100.0 for _, v in seen.applied[since:])


@pytest.mark.parametrize("backend", ["udp", "serial"])
def test_the_loop_resumes_within_a_second_of_a_device_reboot(
    tmp_path: Path, backend: str, report: list[str]
) -> None:
    """Kill -9 and restart the emulator, ``REBOOTS`` times under a running loop: samples are
    published again within ``RESUME_BOUND`` of each ready line, every reboot is counted in
    /diagnostics, and the controller's commands drive the output again."""
    link = ("--link", str(tmp_path / "rig")) if backend == "serial" else ()
    resumed_after: list[float] = []
    with emulator(backend, *link) as device, hardware_run(tmp_path) as run:
        start_loop(run, device, {"status_period": 0.1})
        seen = run.side.seen
        assert seen.wait(lambda s: len(s.displacement) > 1000 and tracking(s, 0), START), run.logs()
        for reboot in range(1, REBOOTS + 1):
            ready = device.reboot()
            with seen.changed:
                published, applied = len(seen.displacement), len(seen.applied)
            assert seen.wait(lambda s, n=published: len(s.displacement) > n, 10.0), run.logs()
            resumed_after.append(time.monotonic() - ready)
            assert seen.wait(
                lambda s, k=reboot: int(s.diagnostics[-1].get("device_reboots", -1)) == k, 10.0
            ), seen.latest_diagnostics()
            assert seen.wait(lambda s, n=applied: tracking(s, n), 10.0), run.logs()
        assert run.nodes["hardware_driver"].returncode is None
    times = ", ".join(f"{t * 1e3:.0f}" for t in resumed_after)
    report.append(
        f"device reboot over {backend} under a running loop: samples published again "
        f"{times} ms after the new emulator's ready line (median "
        f"{statistics.median(resumed_after) * 1e3:.0f} ms, {REBOOTS} reboots)"
    )
    assert max(resumed_after) <= RESUME_BOUND, resumed_after
