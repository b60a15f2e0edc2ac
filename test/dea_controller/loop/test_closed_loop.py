"""The control laws on the paper's plant, without ROS: the figures the nodes must reproduce."""

from __future__ import annotations

import numpy as np
import pytest

from dea_controller.analysis.metrics import tracking_errors, whole_periods
from dea_controller.laws import OpenLoopController, PbsmcController, PidController
from dea_controller.laws.catalogue import PBSMC
from dea_controller.laws.pbsmc import DEFAULT_PBSMC_GAINS
from dea_controller.laws.pid import DEFAULT_PID_GAINS, OutputLimits
from dea_controller.loop.batch_loop import simulate_batch
from dea_controller.loop.closed_loop import simulate
from dea_controller.loop.law_builders import build_batch_controller
from dea_controller.loop.reference import SineTrajectory
from dea_controller.loop.voltage_map import VoltageMap
from dea_plant_sim.model import DeaModelParams, quasi_static_voltage
from dea_plant_sim.plant import DeaPlant
from dea_plant_sim.sensor import LaserSensor

AMPLITUDE = 1e-4  # m: Table 3's sines, 0.2 mm peak to peak
# (e_m, e_rms) in % that the default PBSMC gives on the paper's plant, as measured (seeded
# noise: the same on every run). A change may move e_m by one sensor LSB (a sample's
# quantisation flips) and e_rms by a tenth; more is a change in the loop's accuracy.
MEASURED_PBSMC = {0.5: (0.608, 0.238), 1.0: (0.887, 0.443), 4.0: (2.803, 1.800)}
LSB_PERCENT = 100.0 * LaserSensor().resolution / (2 * AMPLITUDE)  # 0.305 %
RMS_MARGIN = 1.1
VMAP = VoltageMap()


def errors(controller, frequency: float):  # type: ignore[no-untyped-def]
    record = simulate(controller, SineTrajectory(AMPLITUDE, 1.5e-4, frequency), 3 / frequency)
    window = whole_periods(record.time, 1 / frequency)
    return tracking_errors(record.measurement[window], record.reference[window])


@pytest.mark.parametrize("frequency", sorted(MEASURED_PBSMC))
def test_default_pbsmc_keeps_its_measured_accuracy(frequency: float) -> None:
    """Within one LSB of its measured e_m and a tenth of its e_rms (the paper's PBSMC row,
    measured on the rig, is 5-8x above: 4.26-8.72 % e_m)."""
    e = errors(PbsmcController(DEFAULT_PBSMC_GAINS, lower_bound=0.0), frequency)
    measured_m, measured_rms = MEASURED_PBSMC[frequency]
    assert e.max_error_percent <= measured_m + LSB_PERCENT
    assert e.rms_error_percent <= measured_rms * RMS_MARGIN


def test_open_loop_errors_grow_with_frequency() -> None:
    model = DeaModelParams().to_si()
    e = [
        errors(OpenLoopController(lambda x: VMAP.force(quasi_static_voltage(x, model))), f)
        for f in (0.5, 1.0, 4.0)
    ]
    assert e[0].rms_error_percent < e[1].rms_error_percent < e[2].rms_error_percent
    assert e[0].max_error_percent < e[1].max_error_percent < e[2].max_error_percent


def test_default_pid_tracks_too() -> None:
    """The PID baseline, tuned with the same budget, is not handicapped (see README)."""
    pid = PidController(DEFAULT_PID_GAINS, OutputLimits(0.0, VMAP.max_force))
    assert errors(pid, 1.0).rms_error_percent < 1.0


class RecordingPlant(DeaPlant):
    """The simulated plant, noting every (voltage, dt) it is stepped with."""

    def __init__(self) -> None:
        super().__init__()
        self.steps: list[tuple[float, float]] = []

    def step(self, voltage: float, dt: float) -> None:
        self.steps.append((voltage, dt))
        super().step(voltage, dt)


class RecordingLaw:
    """PBSMC at its defaults, noting the (reference, dt) of every step."""

    kind = "pbsmc"

    def __init__(self) -> None:
        self.law = PbsmcController(DEFAULT_PBSMC_GAINS, lower_bound=0.0)
        self.calls: list[tuple[float, float]] = []

    def reset(self) -> None:
        self.law.reset()

    def step(self, reference: float, measurement: float, dt: float) -> float:
        self.calls.append((reference, dt))
        return self.law.step(reference, measurement, dt)

    @property
    def terms(self):  # type: ignore[no-untyped-def]
        return self.law.terms


def pbsmc() -> PbsmcController:
    return PbsmcController(DEFAULT_PBSMC_GAINS, lower_bound=0.0)


SINE = SineTrajectory(1e-4, 1.5e-4, 4.0)


def same_record(a, b) -> bool:  # type: ignore[no-untyped-def]
    return all(
        np.array_equal(getattr(a, f), getattr(b, f))
        for f in ("time", "reference", "measurement", "output", "voltage", "saturated", "answered")
    )


def test_a_zero_latency_is_the_lockstep_loop_and_whole_periods_are_command_delay() -> None:
    """A latency of 0 s gives the loop without one bit for bit; one of exactly two periods gives
    command_delay=2 bit for bit (the command in force from the sample two periods later)."""
    lockstep = simulate(pbsmc(), SINE, 0.3)
    assert same_record(simulate(pbsmc(), SINE, 0.3, latency=lambda: 0.0), lockstep)
    assert same_record(
        simulate(pbsmc(), SINE, 0.3, latency=lambda: 2e-3),
        simulate(pbsmc(), SINE, 0.3, command_delay=2),
    )
    assert lockstep.answered.all()


def test_a_late_command_takes_effect_at_its_arrival_and_never_overtakes() -> None:
    """0.4 ms of latency: each period is stepped 0.4 ms under the old voltage, then 0.6 ms
    under the new. A command 3 ms late followed by ones on time: they wait for it (a topic
    delivers in order), so the plant never steps under them before it arrives."""
    plant = RecordingPlant()
    record = simulate(pbsmc(), SINE, 0.05, plant=plant, latency=lambda: 0.4e-3)
    first_steps = plant.steps[2 * 10 : 2 * 10 + 2]  # sample 10: two steps
    assert [dt for _, dt in first_steps] == pytest.approx([0.4e-3, 0.6e-3])
    assert first_steps[0][0] == record.voltage[9]
    assert first_steps[1][0] == record.voltage[10]

    delays = iter([0.0, 3e-3] + [0.0] * 100)
    plant = RecordingPlant()
    record = simulate(pbsmc(), SINE, 0.05, plant=plant, latency=lambda: next(delays))
    in_force = {}  # ns from which a voltage is held -> that voltage
    elapsed = 0.0
    for voltage, dt in plant.steps:
        in_force[round(elapsed * 1e9)] = voltage
        elapsed += dt
    # sample 1's command arrives at 4 ms; those of samples 2 and 3 (on time at 2 and 3 ms)
    # wait behind it and arrive with it and with sample 4's (on time), the newest in force
    assert all(v == 0.0 for t, v in in_force.items() if t < 4_000_000)
    assert in_force[4_000_000] == record.voltage[4] != 0.0
    assert in_force[5_000_000] == record.voltage[5]


def test_an_unanswered_sample_is_never_seen_by_the_law() -> None:
    """Every third sample drawn as missed: the law steps only on the others, its dt measured
    across the gap (2 ms after a miss), and the missed samples are marked unanswered."""
    draws = iter([None if k % 3 == 2 else 0.0 for k in range(200)])
    law = RecordingLaw()
    record = simulate(law, SINE, 0.1, latency=lambda: next(draws))
    assert not record.answered[2::3].any()
    assert record.answered[0::3].all()
    dts = [round(dt * 1e3, 6) for _, dt in law.calls]
    assert dts[:4] == [1.0, 2.0, 1.0, 2.0]  # sample 0 starts the law: no step
    assert record.voltage[2] == record.voltage[1]


def test_the_reference_lead_gives_the_law_the_reference_ahead_and_eq17_the_one_at_the_stamp() -> (
    None
):
    """reference_lead=3 ms: the law is given x_d(t_k + 3 ms), and with 0.4 ms (less than a
    period) x_d(t_k + 0.4 ms), interpolated; the record (what eq. 17 scores) keeps x_d(t_k); a
    negative lead is refused."""
    law = RecordingLaw()
    record = simulate(law, SINE, 0.05, reference_lead=3e-3)
    k = 20
    assert law.calls[k - 1][0] == pytest.approx(SINE.sample(record.time[k] + 3e-3).position)
    assert record.reference[k] == SINE.sample(record.time[k]).position
    law = RecordingLaw()
    simulate(law, SINE, 0.05, reference_lead=0.4e-3)  # less than a period: interpolated
    assert law.calls[k - 1][0] == pytest.approx(
        SINE.sample(record.time[k] + 0.4e-3).position, abs=1e-12
    )
    with pytest.raises(ValueError, match="reference_lead"):
        simulate(pbsmc(), SINE, 0.05, reference_lead=-1e-3)


@pytest.mark.parametrize("kind", ["pbsmc", "pid"])
def test_a_reference_lead_of_the_loops_delay_helps_a_delayed_loop(kind: str) -> None:
    """Commands 2 ms late at 4 Hz: a lead of 2 ms lowers e_rms, for PBSMC and for PID."""

    def e_rms(lead: float) -> float:
        law = (
            pbsmc()
            if kind == "pbsmc"
            else PidController(DEFAULT_PID_GAINS, OutputLimits(0.0, VMAP.max_force))
        )
        record = simulate(law, SINE, 1.0, latency=lambda: 2e-3, reference_lead=lead)
        window = whole_periods(record.time, 0.25)
        return tracking_errors(
            record.measurement[window], record.reference[window]
        ).rms_error_percent

    assert e_rms(2e-3) < e_rms(0.0)


@pytest.mark.parametrize("draw", [float("nan"), -1e-3, float("inf")])
def test_a_latency_draw_no_loop_can_have_is_refused_with_the_sample(draw: float) -> None:
    """NaN, a negative (a command before its sample) or an infinite latency: ValueError naming
    the draw and the sample, not a crash deep in the loop or a command applied early."""
    with pytest.raises(
        ValueError, match=r"latency draw must be None or finite and >= 0 s.*sample 0"
    ):
        simulate(pbsmc(), SINE, 0.01, latency=lambda: draw)


def test_a_five_sample_dropout_at_any_phase_costs_pbsmc_little() -> None:
    """Five samples missed anywhere in the second or third period, the law stepping over the
    gap: PBSMC at its node's defaults stays within 1.5x its undisturbed e_m and 1.1x its e_rms
    at 1 Hz (measured: 1.18x and 1.005x at the worst phase). The undisturbed loop and the 12
    phases run as one batch (each loop as its one-at-a-time run: test_batch_loop)."""
    starts = list(range(1000, 3000, 167))
    n = 3001  # 3 s at 1 kHz, both ends
    latency = np.full((1 + len(starts), n), 0.5e-3)
    for row, start in enumerate(starts, 1):
        latency[row, start : start + 5] = np.nan  # never answered
    loops = latency.shape[0]
    record = simulate_batch(
        build_batch_controller(PBSMC, [{}] * loops),
        SineTrajectory(AMPLITUDE, 1.5e-4, 1.0),
        3.0,
        [DeaModelParams()] * loops,
        latency=latency,
    )
    window = whole_periods(record.time, 1.0)
    errors = [
        tracking_errors(record.measurement[i][window], record.reference[i][window])
        for i in range(loops)
    ]
    undisturbed = errors[0]
    assert record.answered[0].all()
    for row, start in enumerate(starts, 1):
        e = errors[row]
        assert not record.answered[row, start : start + 5].any()
        assert e.max_error_percent <= 1.5 * undisturbed.max_error_percent, start
        assert e.rms_error_percent <= 1.1 * undisturbed.rms_error_percent, start
