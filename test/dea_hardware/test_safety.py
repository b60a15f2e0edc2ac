"""The safety layer: the output never leaves [0, max_voltage], never rises or falls faster than
the slew rate unless a fault drops it to 0 V, and every fault holds 0 V until it clears."""

from __future__ import annotations

import math

import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from dea_hardware.safety import Fault, SafetyConfig, SafetyLayer

PERIOD = 1e-3  # s, one sample at 1 kHz
CONFIG = SafetyConfig()


def running(config: SafetyConfig = CONFIG) -> SafetyLayer:
    """A layer with a valid sample and a 0 V command at t = 0."""
    layer = SafetyLayer(config)
    layer.sample(1e-4, 0.0)
    layer.command(0.0, 0.0)
    layer.output(0.0)
    return layer


def drive(layer: SafetyLayer, commands: list[float], t0: float = 0.0) -> list[float]:
    """One command and one good sample per period from ``t0``; the outputs, V."""
    outputs = []
    for k, voltage in enumerate(commands, start=1):
        now = t0 + k * PERIOD
        layer.sample(1e-4, now)
        layer.command(voltage, now)
        outputs.append(layer.output(now))
    return outputs


HOSTILE = {
    "nan": [math.nan] * 5,
    "inf": [math.inf] * 5,
    "-inf": [-math.inf] * 5,
    "negative": [-100.0, -1e9, -0.0],
    "huge": [1e12, 5000.0, 4500.0, 1e300],
    "rapid steps": [0.0, 4000.0] * 50,
    "mixed": [2000.0, math.nan, 4000.0, -math.inf, 1e9, -5.0, 3000.0] * 20,
}


@pytest.mark.parametrize("name", list(HOSTILE))
def test_hostile_commands_stay_in_range_and_within_the_slew_rate(name: str) -> None:
    """Every output in [0, 4000] V; each change within slew_rate * dt, or a drop to 0 V."""
    layer = running()
    previous = 0.0
    for out in drive(layer, [1500.0] * 200 + HOSTILE[name]):
        assert 0.0 <= out <= CONFIG.max_voltage
        assert out == 0.0 or abs(out - previous) <= CONFIG.slew_rate * PERIOD * (1 + 1e-12)
        previous = out


def test_non_finite_command_drops_to_zero_and_a_finite_one_recovers() -> None:
    layer = running()
    assert drive(layer, [1000.0] * 20)[-1] == pytest.approx(1000.0)
    (out,) = drive(layer, [math.nan], t0=0.02)
    assert out == 0.0
    assert layer.faults(0.021) & Fault.NON_FINITE_COMMAND
    assert layer.counts.non_finite_commands == 1
    outs = drive(layer, [1000.0] * 20, t0=0.021)
    assert outs[0] == pytest.approx(CONFIG.slew_rate * PERIOD)  # ramps up again from 0 V
    assert layer.faults(0.041) == Fault.NONE


def test_commands_are_clipped_not_obeyed() -> None:
    """-5 V gives 0 V, 1e12 V gives max_voltage (after the ramp); both counted."""
    layer = running()
    assert set(drive(layer, [-5.0] * 5)) == {0.0}
    assert drive(layer, [1e12] * 100, t0=0.005)[-1] == CONFIG.max_voltage
    assert layer.counts.clipped_commands == 105


def test_watchdog_drops_to_zero_after_command_timeout() -> None:
    """Commands stop at 10 ms: the output holds until 60 ms, then is 0 V (samples still come)."""
    layer = running()
    drive(layer, [2000.0] * 10)
    for k in range(11, 120):
        now = k * PERIOD
        layer.sample(1e-4, now)
        out = layer.output(now)
        if now - 0.010 <= CONFIG.command_timeout:
            assert out > 0.0
        else:
            assert out == 0.0
            assert layer.faults(now) & Fault.COMMAND_TIMEOUT


def test_the_command_timeout_runs_from_the_sample_a_command_answers() -> None:
    """A command arriving at 10 ms that answers a sample taken at 7 ms holds the output until
    57 ms, not 60: the timeout counts from the measurement (a killed controller's last command,
    however late the middleware delivers it, runs out within command_timeout of the kill)."""
    layer = running()
    layer.sample(1e-4, 0.010)
    layer.command(2000.0, 0.010, sample_age=0.003)
    assert layer.next_deadline(0.010) == pytest.approx(0.057)
    layer.sample(1e-4, 0.040)
    assert not layer.faults(0.057 - 1e-9) & Fault.COMMAND_TIMEOUT
    assert layer.faults(0.057 + 1e-9) & Fault.COMMAND_TIMEOUT
    assert layer.output(0.058) == 0.0


def test_a_command_with_a_non_finite_sample_age_is_never_fresh() -> None:
    layer = running()
    layer.command(2000.0, 0.010, sample_age=math.nan)
    assert layer.faults(0.010) & Fault.COMMAND_TIMEOUT
    assert layer.output(0.010) == 0.0


def test_link_without_samples_drops_to_zero_and_recovers_with_them() -> None:
    layer = running()
    drive(layer, [2000.0] * 10)
    for k in range(11, 80):  # commands keep coming, samples do not
        layer.command(2000.0, k * PERIOD)
        out = layer.output(k * PERIOD)
    assert out == 0.0
    assert layer.faults(0.079) == Fault.SAMPLE_TIMEOUT
    assert drive(layer, [2000.0], t0=0.079)[0] > 0.0


@pytest.mark.parametrize("position", [math.nan, math.inf, -0.02, 0.02, 0.5, -1.0])
def test_a_bad_sample_latches_zero_volts_until_reset(position: float) -> None:
    layer = running()
    drive(layer, [2000.0] * 10)
    layer.sample(position, 0.011)
    assert layer.output(0.011) == 0.0
    assert set(drive(layer, [2000.0] * 30, t0=0.011)) == {0.0}  # good samples do not clear it
    layer.reset()
    assert drive(layer, [2000.0], t0=0.041)[0] > 0.0


def test_emergency_stop_holds_zero_until_reset() -> None:
    layer = running()
    drive(layer, [3000.0] * 40)
    layer.emergency_stop()
    assert set(drive(layer, [3000.0] * 100, t0=0.04)) == {0.0}
    assert layer.faults(0.14) == Fault.EMERGENCY_STOP
    layer.reset()
    assert drive(layer, [3000.0], t0=0.14)[0] == pytest.approx(CONFIG.slew_rate * PERIOD)


def test_an_internal_error_drops_to_zero_at_once_and_holds_it_until_reset() -> None:
    """Not ramped down: 0 V at the next output; fresh commands and samples do not clear it."""
    layer = running()
    drive(layer, [3000.0] * 40)
    layer.internal_error()
    assert set(drive(layer, [3000.0] * 100, t0=0.04)) == {0.0}
    assert layer.faults(0.14) == Fault.INTERNAL_ERROR
    assert layer.counts.faults_raised["INTERNAL_ERROR"] == 1
    layer.reset()
    assert drive(layer, [3000.0], t0=0.14)[0] == pytest.approx(CONFIG.slew_rate * PERIOD)


def test_zero_volts_before_the_first_command_and_sample() -> None:
    layer = SafetyLayer()
    assert layer.output(0.0) == 0.0
    layer.command(2000.0, 0.001)
    assert layer.output(0.001) == 0.0  # no sample yet
    assert layer.faults(0.001) == Fault.SAMPLE_TIMEOUT


def test_the_default_slew_rate_lets_a_4_hz_0_to_4_kv_sine_through() -> None:
    """The paper's fastest reference, 4 Hz over the full 0-4 kV: tracked within 1 V."""
    layer = running()
    commands = [2000.0 - 2000.0 * math.cos(2 * math.pi * 4.0 * k * PERIOD) for k in range(1000)]
    outputs = drive(layer, commands)
    assert max(abs(o - c) for o, c in zip(outputs, commands, strict=True)) < 1.0


@pytest.mark.parametrize(
    ("kwargs", "match"),
    [
        ({"max_voltage": 5000.0}, "above the absolute ceiling"),
        ({"max_voltage": -1.0}, "max_voltage must be positive"),
        ({"max_voltage": math.nan}, "max_voltage must be positive"),
        ({"command_max_age": 0.0}, "command_max_age must be positive"),
        ({"slew_rate": 0.0}, "slew_rate must be positive"),
        ({"command_timeout": math.inf}, "command_timeout must be positive and finite"),
        ({"sensor_min": 0.02, "sensor_max": -0.02}, "sensor_min must be below"),
    ],
)
def test_unsafe_configuration_is_refused(kwargs: dict[str, float], match: str) -> None:
    with pytest.raises(ValueError, match=match):
        SafetyConfig(**kwargs)


steps = st.lists(
    st.tuples(
        st.floats(min_value=1e-5, max_value=0.2),  # dt, s
        st.one_of(st.none(), st.floats(allow_nan=True, allow_infinity=True)),  # command
        st.one_of(st.none(), st.floats(allow_nan=True, allow_infinity=True)),  # sample
        st.booleans(),  # emergency stop pressed now
        st.booleans(),  # reset pressed now
    ),
    max_size=200,
)


@settings(max_examples=300, deadline=None)
@given(steps)
def test_any_input_sequence_keeps_the_guarantees(sequence: list[tuple]) -> None:  # type: ignore[type-arg]
    """Random commands, samples, gaps, e-stops and resets: in range, slew-limited or 0 V, and 0 V
    whenever the last valid command or sample is older than its timeout."""
    layer = SafetyLayer()
    now, previous = 0.0, 0.0
    last_command: float | None = None
    for dt, command, sample, stop, reset in sequence:
        now += dt
        if sample is not None:
            layer.sample(sample, now)
        if command is not None:
            layer.command(command, now)
            if math.isfinite(command):
                last_command = now
        if stop:
            layer.emergency_stop()
        if reset:
            layer.reset()
        out = layer.output(now)
        assert 0.0 <= out <= CONFIG.max_voltage
        assert out == 0.0 or abs(out - previous) <= CONFIG.slew_rate * dt * (1 + 1e-9) + 1e-9
        if last_command is None or now - last_command > CONFIG.command_timeout:
            assert out == 0.0
        previous = out


def test_reset_clears_only_the_latched_faults() -> None:
    """After a NaN command, reset (for an e-stop) does not bring the voltage back: only a finite
    command does."""
    layer = running()
    drive(layer, [2000.0] * 10)
    layer.emergency_stop()
    assert drive(layer, [math.nan], t0=0.01) == [0.0]
    layer.reset()
    layer.sample(1e-4, 0.012)
    assert layer.output(0.012) == 0.0
    assert layer.faults(0.012) == Fault.NON_FINITE_COMMAND


def test_a_non_finite_clock_reading_is_a_timeout_not_fresh_input() -> None:
    layer = running()
    drive(layer, [2000.0] * 10)
    layer.command(2000.0, math.nan)
    assert layer.output(math.nan) == 0.0
    assert layer.faults(0.011) & Fault.COMMAND_TIMEOUT


def test_a_sample_at_the_adc_rail_latches_even_inside_the_range() -> None:
    layer = running()
    drive(layer, [1000.0] * 20)
    layer.sample(1e-4, 0.021, at_rail=True)
    assert layer.output(0.021) == 0.0
    assert Fault.SENSOR_FAULT in layer.faults(0.021)


def test_a_lost_link_holds_zero_until_restored_and_fresh_inputs_arrive() -> None:
    layer = running()
    drive(layer, [1000.0] * 20)
    layer.link_down()
    now = 0.021
    layer.sample(1e-4, now)
    layer.command(1000.0, now)
    assert layer.output(now) == 0.0  # inputs while the link is down do not restart it
    layer.link_up()
    assert Fault.LINK_DOWN not in layer.faults(now)
    drive(layer, [1000.0] * 5, t0=now)
    assert layer.last_output > 0.0


def test_disarm_forgets_the_command_in_force() -> None:
    """After disarm (the output disabled), 0 V until a new command, then a ramp from 0 V."""
    layer = running()
    drive(layer, [3000.0] * 50)
    layer.disarm()
    layer.sample(1e-4, 0.051)
    assert layer.output(0.051) == 0.0
    assert Fault.COMMAND_TIMEOUT in layer.faults(0.051)
    layer.command(3000.0, 0.052)
    layer.sample(1e-4, 0.052)
    assert layer.output(0.052) <= CONFIG.slew_rate * 0.001 * (1 + 1e-12)


def test_next_deadline_is_the_earliest_running_watchdog():
    layer = SafetyLayer(SafetyConfig(command_timeout=0.05, sample_timeout=0.02))
    assert layer.next_deadline(0.0) == math.inf  # nothing has arrived: none runs
    layer.command(100.0, 1.0)
    assert layer.next_deadline(1.0) == pytest.approx(1.05)
    layer.sample(1e-4, 1.01)
    assert layer.next_deadline(1.01) == pytest.approx(1.03)
    assert layer.next_deadline(1.04) == pytest.approx(1.05)  # the sample watchdog ran out
    assert layer.next_deadline(1.06) == math.inf
