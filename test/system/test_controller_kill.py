"""The same kill test against the simulated plant and the rig: kill -9 of the controller, and
the applied voltage falls to 0 V within the command watchdog's timeout.

plant_sim (realtime) and hardware_driver (+ the device emulator) share the rule: no fresh
command for ``command_timeout`` and the output is 0 V. Both publish what they apply on
``dea/applied_voltage`` (plant_sim on every change, the driver with every frame it sends), and
the test watches that topic for either. The bound is the watchdog's own (command_timeout +
one sample) plus ALLOWANCE for DDS delivery and scheduling on this two-core machine; the
measured delay is printed in the test summary.
"""

from __future__ import annotations

import os
import signal
import time
from collections.abc import Iterator
from contextlib import ExitStack, contextmanager
from pathlib import Path

import pytest

from .hardware_harness import (
    DRIVER,
    HardwareRun,
    Seen,
    emulator,
    hardware_run,
    loop_running,
    start_loop,
    zero_after,
)

ALLOWANCE = 0.05  # s: DDS delivery and scheduling, beyond the watchdog's own bound
SAMPLE_PERIOD = 1e-3  # s: plant_sim's, the emulator's and the driver's default
TIMEOUT = 0.05  # s: command_timeout, plant_sim's and the driver's default
START = 30.0  # s for a loop to come up on a busy machine
HELD_SAMPLES = 200  # displacement samples past the bound with the output still at 0 V


def held_at_zero(seen: Seen, since_ns: int, settled_ns: int) -> bool:
    """0 V for good: applied since ``since_ns`` and not left again, while the plant kept
    sampling for HELD_SAMPLES samples past ``settled_ns`` (plant_sim publishes only changes
    of the voltage, so silence on dea/applied_voltage alone would prove nothing)."""
    with seen.changed:
        sampled = sum(1 for s, _ in seen.displacement if s > settled_ns)
    return sampled >= HELD_SAMPLES and zero_after(seen, since_ns) is not None


@contextmanager
def loop(plant: str, workdir: Path) -> Iterator[HardwareRun]:
    """reference_generator (1 Hz sine) + pbsmc_controller + the plant, on the wall clock."""
    with ExitStack() as stack:
        if plant == "rig":
            device = stack.enter_context(emulator("udp"))
            run = stack.enter_context(hardware_run(workdir))
            start_loop(run, device)
        else:
            run = stack.enter_context(hardware_run(workdir))
            run.start("dea_controller", "reference_generator", {"frequency": 1.0})
            run.start("dea_controller", "pbsmc_controller", {})
            run.start("dea_plant_sim", "plant_sim", {"mode": "realtime"})
        yield run


@pytest.mark.parametrize("plant", ["sim", "rig"])
def test_killing_the_controller_brings_zero_volts_within_the_command_timeout(
    tmp_path: Path, plant: str, report: list[str]
) -> None:
    """kill -9 of pbsmc_controller mid-run: the applied voltage is 0 V within
    command_timeout + one sample, and stays there while the plant keeps sampling."""
    with loop(plant, tmp_path) as run:
        seen = run.side.seen
        assert seen.wait(loop_running, START), run.logs()
        t_kill = time.time_ns()
        os.kill(run.nodes["pbsmc_controller"].pid, signal.SIGKILL)
        settled = t_kill + round((TIMEOUT + SAMPLE_PERIOD + ALLOWANCE) * 1e9)
        held = seen.wait(lambda s: held_at_zero(s, t_kill, settled), 10.0)
        with seen.changed:
            history = " ".join(
                f"{(st - t_kill) * 1e-6:.1f} ms: {v:.0f} V" for st, v in seen.applied if st > t_kill
            )
        assert held, f"the applied voltage after the kill: {history[:2000]}\n{run.logs()}"
        first_zero = zero_after(seen, t_kill)
        assert first_zero is not None, history[:2000]
        elapsed = (first_zero - t_kill) * 1e-9
        line = (
            f"kill -9 of the controller ({plant}) -> 0 V after {elapsed * 1e3:.1f} ms "
            f"(command_timeout {TIMEOUT * 1e3:g} ms + one sample {SAMPLE_PERIOD * 1e3:g} ms)"
        )
        report.append(line)
        print(line)
        assert elapsed <= TIMEOUT + SAMPLE_PERIOD + ALLOWANCE, history[:2000]
        if plant == "rig":
            assert seen.wait(lambda s: "COMMAND_TIMEOUT" in s.diagnostics[-1]["faults"], 5.0)
            assert run.nodes[DRIVER].returncode is None
        else:
            assert run.nodes["plant_sim"].returncode is None
