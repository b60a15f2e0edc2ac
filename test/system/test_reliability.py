"""The reliability benchmark's experiments, with fewer trials, as pass/fail properties.

``bench/reliability.py`` measures at the device (a wire tap between the driver and the
emulator, each its own process) what hostile commands, fuzzed frames, kills and reboots do;
here the same code runs with small counts and the properties it measures must hold: nothing
above the ceiling or faster than the slew limit reaches the device, no end crashes and every
fuzzed frame is dropped and counted, a kill reaches 0 V at the device, a rebooted device is
driven again. The figures are printed in the suite's summary.
"""

from __future__ import annotations

from pathlib import Path

import pytest

from rigkit import reliability


def test_hostile_commands_never_reach_the_device_above_the_ceiling_or_faster_than_the_slew(
    tmp_path: Path, report: list[str]
) -> None:
    """1000 hostile commands (NaN, inf, huge, denormal, 0-4 kV steps, bursts, stale and future
    stamps) into a running driver: every frame at the device is within the limits, and every
    command stamped 10 s back or not finite is accounted for.

    Each such command is counted by what the driver did with it (stale, or non-finite), or was
    replaced unseen in its keep-last-1 queue by a newer one (the bursts' by design; on a loaded
    machine others too). A NaN that arrives after command_max_age is dropped as stale before
    it is looked at, so how many count as non-finite depends on the machine; that a non-finite
    command drops the output to 0 V at once is the driver's unit test
    (test_a_non_finite_command_in_a_burst_drops_to_zero_at_once).
    """
    result = reliability.hostile(tmp_path, 1000)
    check = result.check
    report.append(
        f"hostile: {sum(result.published.values())} commands -> {check.frames} frames at the "
        f"device, {check.above_ceiling} above the ceiling, {check.too_fast} too fast; "
        f"{result.dropped}"
    )
    assert check.frames > 500
    assert check.above_ceiling == 0
    assert check.too_fast == 0
    assert result.driver_alive
    stale = int(result.dropped.get("dropped_commands stale", 0))
    lost = result.overwritten
    assert lost >= 0, (result.received, result.published)
    assert stale > 0, result.dropped  # some of those stamped 10 s back were surely taken
    assert stale + lost >= result.published["stale_10s"], (result.dropped, lost)
    non_finite = int(result.dropped["non_finite_commands"])
    expected = result.published["nan"] + result.published["stale_10s"]
    assert non_finite + stale + lost >= expected, (result.dropped, lost)


@pytest.mark.parametrize("backend", ["udp", "serial"])
@pytest.mark.parametrize("target", ["driver", "device"])
def test_fuzzed_frames_crash_neither_end_and_are_dropped_and_counted(
    tmp_path: Path, report: list[str], target: str, backend: str
) -> None:
    """1000 fuzzed frames (random, bad checksum, valid checksum over extreme fields, replays)
    into one end over one link: both ends keep running, the loop goes on, drops are counted."""
    injected = 1000
    result = reliability.fuzz(tmp_path, target, backend, injected, expect_drops=injected * 9 // 10)
    report.append(
        f"fuzz {target}/{backend}: {result.injected} frames, dropped {result.dropped} "
        f"(total {sum(result.dropped.values())}), {result.kernel_dropped} lost in the kernel's "
        "buffer before the driver read them"
    )
    assert result.alive
    assert result.still_working
    # every frame that is not a genuine next frame is dropped (most of them): counted by
    # reason, or by the kernel when the driver's socket buffer was full
    counted = sum(result.dropped.values()) + result.kernel_dropped
    assert counted >= 0.9 * result.injected, (result.dropped, result.kernel_dropped)


@pytest.mark.parametrize("victim", ["pbsmc_controller", "hardware_driver"])
def test_kill_9_reaches_zero_volts_at_the_device(
    tmp_path: Path, report: list[str], victim: str
) -> None:
    """Up to three kill -9 trials, as many as the machine lets measure: each time the device
    goes to 0 V the way the victim's death allows (a killed controller: by the driver's 0 V
    command once command_timeout runs out; a killed driver: by the device's own watchdog),
    within command_timeout + one sample + a scheduling allowance of 100 ms. The allowance is
    for a shared, loaded machine (measured beside a CPU hog: about one trial in a hundred takes
    73 ms); the share within command_timeout + one sample is the benchmark's figure
    (bench/reliability.py --only kill, 100 trials)."""
    result = reliability.kill_trials(tmp_path, victim, 3)
    report.append(
        f"kill -9 {victim} x3: at the device after "
        + ", ".join(f"{delay * 1e3:.1f} ms by the {how}" for delay, how in result.measured)
    )
    assert result.failed == 0, "\n".join(result.failures)
    # A trial measures only a live loop: on a machine too loaded for the controller to answer
    # within command_max_age, the kill finds the commands stale already and the trial is
    # remade (up to 5 times per trial asked). At least one must measure; every one that does
    # must reach 0 V in time.
    assert result.delays, result.skip_reasons
    assert set(result.causes) == {"command" if victim == "pbsmc_controller" else "watchdog"}
    assert max(result.delays) <= result.bound + 0.1, result.measured


@pytest.mark.parametrize("backend", ["udp", "serial"])
def test_a_rebooted_device_is_driven_again_within_a_second(
    tmp_path: Path, report: list[str], backend: str
) -> None:
    """The device killed and started again at the same address under a running loop, twice:
    the loop applies voltage again within 1 s of the new device's ready line."""
    result = reliability.reboot_trials(tmp_path, backend, 2)
    report.append(
        f"device reboot over {backend}: resumed after "
        + ", ".join(f"{r * 1e3:.0f}" for r in result.resume)
        + " ms"
    )
    assert result.failed == 0
    assert max(result.resume) < 1.0
