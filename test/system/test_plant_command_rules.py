"""plant_sim on the wall clock applies the hardware driver's command rules: only fresh answers
to its own recent samples act (the others are dropped and counted by reason), and without a
fresh command for ``command_timeout`` the output falls to 0 V. The rules' parameters are
refused with the reason when they could not work."""

from __future__ import annotations

import itertools
import json
import os
import subprocess
from pathlib import Path

import pytest

from dea_controller.experiments.processes import find_executable, ros_arguments
from dea_interfaces.contract import VOLTAGE_COMMAND_TOPIC, set_stamp
from dea_interfaces.msg import VoltageCommand

from .hardware_harness import hardware_run
from .harness import env_for, new_domain_id

ALLOWANCE = 0.05  # s: DDS delivery and scheduling, beyond the watchdog's own bound
SAMPLE_PERIOD = 1e-3  # s, plant_sim's default
START = 30.0  # s for a node to come up on a busy machine
TIMEOUT = 0.05  # s, command_timeout (default)
HOSTILE_ROUNDS = 300  # of one command stamped 10 s back and one 10 s ahead, at 3000 V
TEN_SECONDS = 10_000_000_000  # ns
FRESH_VOLTAGE = 2000.0  # V


@pytest.mark.no_loop
@pytest.mark.parametrize(
    ("parameters", "reason"),
    [
        ({"command_timeout": 0.0}, "plant_sim: command_timeout must be > 0 s, got 0.0"),
        ({"command_timeout": "inf"}, "plant_sim: command_timeout must be finite (> 0 s), got inf"),
        ({"command_max_age": -0.001}, "plant_sim: command_max_age must be > 0 s, got -0.001"),
        ({"command_max_age": 0.0005}, "below one sample period"),
        ({"command_max_age": 0.1}, "exceeds command_timeout"),
    ],
)
def test_command_rules_that_cannot_work_are_refused_with_the_reason(
    parameters: dict[str, object], reason: str
) -> None:
    """Exit status 2 and the reason: a timeout that never or always fires, a max age that
    admits no command (below the 1 kHz period) or one older than the watchdog allows."""
    result = subprocess.run(
        [
            str(find_executable("dea_plant_sim", "plant_sim")),
            *ros_arguments({"mode": "realtime", **parameters}),
        ],
        capture_output=True,
        text=True,
        timeout=30,
        env={**os.environ, **env_for(new_domain_id())},
        check=False,
    )
    assert result.returncode == 2, result.stdout + result.stderr
    assert reason in result.stderr


def command(stamp_ns: int, voltage: float) -> VoltageCommand:
    msg = VoltageCommand()
    set_stamp(msg.header.stamp, stamp_ns)
    msg.voltage = voltage
    return msg


def test_only_fresh_answers_to_its_own_samples_drive_the_realtime_plant(tmp_path: Path) -> None:
    """Commands stamped 10 s in the past (a replayed bag) or 10 s ahead, at 3000 V, while the
    plant samples: none is applied (dea/applied_voltage stays silent, the output at rest) and
    each is counted by reason in the stats file. Then answers copying the newest sample's stamp
    drive the output to 2000 V, and when they stop it falls back to 0 V."""
    stats_file = tmp_path / "stats.json"
    with hardware_run(tmp_path) as run:
        seen = run.side.seen
        commands = run.side.node.create_publisher(VoltageCommand, VOLTAGE_COMMAND_TOPIC, 100)
        plant = run.start(
            "dea_plant_sim", "plant_sim", {"mode": "realtime", "stats_file": str(stats_file)}
        )
        assert seen.wait(
            lambda s: len(s.displacement) > 100 and commands.get_subscription_count() > 0, START
        ), run.logs()

        def newest_sample() -> int:
            with seen.changed:
                return seen.displacement[-1][0]

        def next_sample(after_ns: int) -> bool:
            return seen.wait(lambda s: s.displacement[-1][0] > after_ns, 5.0)

        for k in range(2 * HOSTILE_ROUNDS):  # one per sample: the plant keeps only the newest
            newest = newest_sample()
            offset = -TEN_SECONDS if k % 2 == 0 else TEN_SECONDS  # a replayed bag; no sample yet
            commands.publish(command(newest + offset, 3000.0))
            assert next_sample(newest), run.logs()
        hostile_end = newest_sample()
        assert next_sample(hostile_end + 200_000_000)  # the last ones had time to arrive
        assert not seen.applied, seen.applied[:10]  # nothing hostile changed the output
        fresh = 0
        while not any(v == FRESH_VOLTAGE for _, v in seen.applied) and fresh < 200:
            newest = newest_sample()  # answered as a controller does: with the sample's stamp
            commands.publish(command(newest, FRESH_VOLTAGE))
            fresh += 1
            assert next_sample(newest), run.logs()
        assert any(v == FRESH_VOLTAGE for _, v in seen.applied), run.logs()
        # no more commands: the watchdog takes the output to 0 V
        assert seen.wait(lambda s: s.applied[-1][1] == 0.0, 5.0), seen.applied[-5:]
        zero_at = seen.applied[-1][0]
        assert [v for _, v in seen.applied] == [FRESH_VOLTAGE, 0.0]
        plant.stop()
        log = plant.output()
    stats = json.loads(stats_file.read_text())
    dropped = stats["dropped_commands"]
    # one hostile command per sample may still be overwritten in the plant's keep-last-1
    # queue before it is taken: bounds, never more than were sent
    assert 0 < dropped["stale"] <= HOSTILE_ROUNDS + fresh, dropped
    assert 0 < dropped["future"] <= HOSTILE_ROUNDS, dropped
    assert dropped["future"] + dropped["stale"] + dropped["unknown_stamp"] == dropped["total"]
    assert f"{dropped['total']} dropped commands (stale {dropped['stale']}" in log
    assert stats["command_timeouts"] == 1
    # the timeout runs from the sample the last accepted command answered: the last one sent
    # (``newest``) or, if that one came too late (stale: a loaded machine), one before it. Held
    # until it ran out, and at 0 V within one sample + ALLOWANCE of it (one clock: the system's)
    runs_out = stats["command_runs_out_ns"]  # integers: a float has 256 ns steps here
    assert runs_out - round(TIMEOUT * 1e9) <= newest
    assert runs_out <= zero_at <= runs_out + round((SAMPLE_PERIOD + ALLOWANCE) * 1e9)


# s of plant time; the start leaves a second for this process to get the plant's samples (it may
# be matched with the plant's publisher after the plant has started; measured: up to the first
# 55 ms missed, and with a start of 0.3 s the test's first command came after it in 2 runs of 5)
ESTOP_START, ESTOP_DURATION = 1.0, 0.3


def test_the_e_stop_holds_the_realtime_output_at_0_v_over_its_window(tmp_path: Path) -> None:
    """estop_* on the wall clock: every sample answered at 2000 V throughout, and the output
    (dea/applied_voltage) is 2000 V, then 0 V from estop_start, then 2000 V again from its end,
    nothing else; the commands during the e-stop change nothing."""
    params = {
        "mode": "realtime",
        "estop_start": ESTOP_START,
        "estop_duration": ESTOP_DURATION,
        "duration": 2.0,
        # no watchdog fall while the test's answers come late on a loaded machine
        "command_timeout": 1.0,
        "command_max_age": 0.5,
    }
    with hardware_run(tmp_path) as run:
        seen = run.side.seen
        commands = run.side.node.create_publisher(VoltageCommand, VOLTAGE_COMMAND_TOPIC, 100)
        plant = run.start("dea_plant_sim", "plant_sim", params)
        assert seen.wait(
            lambda s: bool(s.displacement) and commands.get_subscription_count() > 0, START
        ), run.logs()
        with seen.changed:
            first = seen.displacement[0][0]
        end_ns = first + round((ESTOP_START + ESTOP_DURATION + 0.1) * 1e9)
        newest = first
        while newest < end_ns:
            commands.publish(command(newest, FRESH_VOLTAGE))
            if not seen.wait(lambda s, n=newest: s.displacement[-1][0] > n, 5.0):
                break  # the plant's run is over
            with seen.changed:
                newest = seen.displacement[-1][0]
        with seen.changed:
            applied = list(seen.applied)
            stamps = [stamp for stamp, _ in seen.displacement]
        plant.stop()
    assert [v for _, v in applied] == [FRESH_VOLTAGE, 0.0, FRESH_VOLTAGE], applied
    # The edges are seen at the first tick (or command) on or after them: the window is as
    # long as asked to within the ticks' spacing, and (from the first sample this process got,
    # which may come after the plant's first) began no later than estop_start. The spacing is
    # the period, or on a loaded machine the plant's longest gap between samples (25.5 ms
    # measured beside a CPU hog: a window can then come out 24 ms short, past one period).
    tick = max(SAMPLE_PERIOD, max(b - a for a, b in itertools.pairwise(stamps)) * 1e-9)
    stopped, released = applied[1][0], applied[2][0]
    assert (stopped - first) * 1e-9 <= ESTOP_START + max(ALLOWANCE, tick), (applied, tick)
    held = (released - stopped) * 1e-9
    assert ESTOP_DURATION - tick <= held <= ESTOP_DURATION + max(ALLOWANCE, tick), (applied, tick)
