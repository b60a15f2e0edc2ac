"""The same kill test against the simulated plant and the rig: kill -9 of the controller, and
the applied voltage falls to 0 V within the command watchdog's timeout.

plant_sim (realtime) and hardware_driver (+ the device emulator) share the rule: no fresh
command answering a sample of the last ``command_timeout`` and the output is 0 V (the timeout
runs from the sample the last command answered, which the controller took before it died).
Both publish what they apply on ``dea/applied_voltage`` (plant_sim on every change, the driver
with every frame it sends), and the test watches that topic for either. The bound is the
watchdog's own (command_timeout + one sample) plus ALLOWANCE for DDS delivery and scheduling on
this two-core machine; the measured delay is printed in the test summary.
"""

from __future__ import annotations

import functools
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
ATTEMPTS = 3  # kills, for one that finds the output driving a voltage


def sampled_past(seen: Seen, settled_ns: int) -> bool:
    """The plant kept sampling for HELD_SAMPLES samples past ``settled_ns``."""
    with seen.changed:
        return sum(1 for s, _ in seen.displacement if s > settled_ns) >= HELD_SAMPLES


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


def driving(seen: Seen) -> bool:
    """The loop runs and the output is a voltage now (its newest applied value)."""
    with seen.changed:
        return loop_running(seen) and seen.applied[-1][1] > 100.0


def applied_at(seen: Seen, instant_ns: int) -> float:
    """The voltage in force at ``instant_ns`` (the newest applied up to it)."""
    with seen.changed:
        return next((v for s, v in reversed(seen.applied) if s <= instant_ns), 0.0)


@pytest.mark.parametrize("plant", ["sim", "rig"])
def test_killing_the_controller_brings_zero_volts_within_the_command_timeout(
    tmp_path: Path, plant: str, report: list[str]
) -> None:
    """kill -9 of pbsmc_controller mid-run, while the output drives a voltage: it is 0 V
    within command_timeout + one sample, and stays there while the plant keeps sampling.

    A kill that finds the output at 0 V already (the sine's trough, or commands dropped as
    late on a loaded machine) measures nothing: the controller is started again and killed
    again, up to ATTEMPTS times."""
    with loop(plant, tmp_path) as run:
        seen = run.side.seen
        for _ in range(ATTEMPTS):
            assert seen.wait(driving, START), run.logs()
            t_kill = time.time_ns()
            os.kill(run.nodes["pbsmc_controller"].pid, signal.SIGKILL)
            settled = t_kill + round((TIMEOUT + SAMPLE_PERIOD + ALLOWANCE) * 1e9)
            # plant_sim publishes only changes of the voltage: silence on dea/applied_voltage
            # proves nothing until the plant has sampled well past the bound
            assert seen.wait(functools.partial(sampled_past, settled_ns=settled), 10.0), run.logs()
            with seen.changed:
                history = " ".join(
                    f"{(st - t_kill) * 1e-6:.1f} ms: {v:.0f} V"
                    for st, v in seen.applied
                    if st > t_kill
                )
            # what was applied up to the kill has arrived by now (it was published before)
            with seen.changed:
                driven_after = any(v > 0.0 for st, v in seen.applied if st > t_kill)
            if applied_at(seen, t_kill) > 0.0 or driven_after:
                break
            run.nodes["pbsmc_controller"].wait(10.0)
            run.start("dea_controller", "pbsmc_controller", {})
        else:
            pytest.fail(f"the output was at 0 V at each of {ATTEMPTS} kills\n{run.logs()}")
        first_zero = zero_after(seen, t_kill)  # and held: the plant sampled on past the bound
        assert first_zero is not None, f"after the kill: {history[:2000]}\n{run.logs()}"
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
