"""The regimes where PBSMC and PID differ, each as a scenario of the ROS-free loop.

Table 3's sines never make PBSMC's force bound bind, and an unsaturated PBSMC is a PID with
gains (kp, ki, kd) (Kikuuwe et al. 2010). The laws differ where the output saturates or the
loop loses its inputs, so each scenario here drives the loop of
:func:`~dea_controller.loop.closed_loop.simulate` (the controller nodes' answer path) into one
such regime:

- ``saturating step``: a 0.3 mm step from rest, near the stroke at 4 kV: the amplifier
  saturates on the way up (overshoot, 2 % settling time);
- ``e-stop``: 1 Hz sine, the amplifier held at 0 V for 0.5 s by an emergency stop, then
  released; the samples say the output is stopped (``Displacement.output_stopped``, as
  ``plant_sim`` and the hardware driver flag them), so the law rests and restarts after it;
- ``e-stop, unreported``: the same stop from a source whose samples do not say so (a driver
  that cannot tell): what the law winds up against the stopped output;
- ``push``: 1 Hz sine, a 3 mN force pulling the membrane back for 0.5 s (a load, a finger);
- ``dropouts``: 1 Hz sine, the sensor silent for 20 ms every 200 ms (the law steps over each
  gap, as a node that missed samples does);
- ``perturbed plant``: 1 and 4 Hz sines on ``dea_plant_sim/config/perturbed_plant.yaml`` under
  the default gains;
- ``paper's gains``: 1 and 4 Hz sines at the paper's 0.1 ms sample time with the paper's gains,
  rescaled (:func:`paper_gains`).

Each law runs as the nodes build it (:func:`~dea_controller.loop.law_builders.build_controller`):
PBSMC, PID with anti-windup and PID without, at their defaults unless the scenario says. Every
figure is measured on the run it describes; :func:`regime_table` prints them.
"""

from __future__ import annotations

import math
from collections.abc import Mapping, Sequence
from dataclasses import dataclass, field

import numpy as np

from dea_controller.analysis.metrics import (
    event_recovery,
    step_response,
    tracking_errors,
    whole_periods,
)
from dea_controller.experiments.sweep_plan import default_duration
from dea_controller.experiments.tuning_cases import AMPLITUDE, OFFSET, VOLTAGE_MAP
from dea_controller.laws.catalogue import PBSMC, PID
from dea_controller.loop.closed_loop import LoopRecord, simulate
from dea_controller.loop.latency_profile import LatencySampler
from dea_controller.loop.law_builders import build_controller
from dea_controller.loop.reference import SineTrajectory, StepTrajectory, Trajectory
from dea_controller.loop.voltage_map import VoltageMap
from dea_plant_sim.disturbances import Disturbances
from dea_plant_sim.model import DeaModelParams
from dea_plant_sim.plant import DeaPlant
from dea_plant_sim.sensor import LaserSensor

STEP_HEIGHT = 0.3e-3  # m: near the static stroke at 4 kV (about 0.34 mm)
EVENT_START, EVENT_END = 1.25, 1.75  # s: the e-stop's and the push's half second
# 3 mN against the actuation force (30 % of the amplifier's at 4 kV) over the event's interval
PUSH = Disturbances(push_force=-3e-3, push_start=EVENT_START, push_duration=EVENT_END - EVENT_START)
ESTOP = Disturbances(estop_start=EVENT_START, estop_duration=EVENT_END - EVENT_START)
# from the second period on, 20 ms of silence every 200 ms
DROPOUTS = Disturbances(dropout_every=0.2, dropout_length=0.02, dropout_start=1.0)
PAPER_SAMPLE_RATE = 10_000.0  # Hz: the paper's 0.1 ms sample time


@dataclass(frozen=True)
class ControllerConfig:
    """A controller as a node would run it: its kind and the parameters it is given."""

    label: str
    kind: str
    values: Mapping[str, float | bool] = field(default_factory=dict)


def paper_gains(voltage_map: VoltageMap = VOLTAGE_MAP) -> dict[str, dict[str, float]]:
    """The paper's gains (Section 4) in this project's units, for PBSMC and PID.

    The paper gives PBSMC lambda 1e-4, F 0.4, ki 220, kp 0.5, kd 1e-4 and PID ki 50, kp 1.2,
    kd 1e-4, for errors in mm and an output whose unit it does not state. Two readings fix them
    here: errors in mm (its figures' unit), and an output scaled so that PBSMC's F = 0.4 is the
    force the amplifier delivers at its limit (the bound's natural value). One factor,
    ``max_force / 0.4`` N per output unit over 1e-3 m per mm, then takes every gain to SI;
    what no reading can change is kept: lambda (s), the ratios ki/kp and kd/kp, and F/kp.
    """
    scale = voltage_map.max_force / 0.4 / 1e-3  # (N per output unit) / (m per mm)
    return {
        PBSMC: {
            "lambda_": 1e-4,
            "force_bound": voltage_map.max_force,
            "kp": 0.5 * scale,
            "ki": 220.0 * scale,
            "kd": 1e-4 * scale,
        },
        PID: {"kp": 1.2 * scale, "ki": 50.0 * scale, "kd": 1e-4 * scale},
    }


def default_laws() -> tuple[ControllerConfig, ...]:
    """PBSMC, PID with anti-windup and PID without, at the nodes' defaults."""
    return (
        ControllerConfig("PBSMC", PBSMC),
        ControllerConfig("PID, anti-windup", PID),
        ControllerConfig("PID, no anti-windup", PID, {"anti_windup": False}),
    )


def paper_laws() -> tuple[ControllerConfig, ...]:
    """The three laws with the paper's gains (:func:`paper_gains`), and a PID with PBSMC's.

    The last one tells the law from its gains: where PBSMC's bound never binds, it is a PID
    with its (kp, ki, kd) and scores as that PID does.
    """
    gains = paper_gains()
    pbsmc_pid = {name: gains[PBSMC][name] for name in ("kp", "ki", "kd")}
    return (
        ControllerConfig("PBSMC (paper's gains)", PBSMC, gains[PBSMC]),
        ControllerConfig("PID, anti-windup (paper's gains)", PID, gains[PID]),
        ControllerConfig(
            "PID, no anti-windup (paper's gains)", PID, {**gains[PID], "anti_windup": False}
        ),
        ControllerConfig("PID with PBSMC's paper kp, ki, kd", PID, pbsmc_pid),
    )


class EventPlant(DeaPlant):
    """Table 1's plant (or another) under the scenario's events, on its own clock.

    ``disturbances``: a push, an e-stop (0 V whatever the command) and sensor dropouts, as
    ``plant_sim`` applies them (the dropouts through :func:`dropouts`); ``sensor``: the plant's
    (the laser's, by default); ``reports_stop``: whether its samples say the output is stopped
    (:attr:`output_stopped`), as ``plant_sim``'s do.
    """

    def __init__(
        self,
        params: DeaModelParams,
        *,
        disturbances: Disturbances | None = None,
        sensor: LaserSensor | None = None,
        reports_stop: bool = True,
    ) -> None:
        super().__init__(params, sensor=sensor)
        self._disturbances = disturbances if disturbances is not None else Disturbances()
        self._reports_stop = reports_stop

    @property
    def output_stopped(self) -> bool:
        """The e-stop in force now (what the next step applies), if the plant reports it."""
        return self._reports_stop and self._disturbances.stopped_at(self.time)

    def step(self, voltage: float, dt: float) -> None:
        """Step as the plant does, with the events in force at the step's start."""
        t = self.time
        self.external_force = self._disturbances.force_at(t)
        if self._disturbances.stopped_at(t):
            voltage = 0.0
        super().step(voltage, dt)


def dropouts(disturbances: Disturbances, sample_rate: float) -> LatencySampler:
    """Sample k unanswered when the sensor is silent at k / ``sample_rate``, the rest at once.

    ``plant_sim`` takes no sample then: the law never sees one, as here.
    """
    counter = iter(range(10**12))
    return lambda: None if disturbances.silent_at(next(counter) / sample_rate) else 0.0


@dataclass(frozen=True)
class Scenario:
    """One regime: a reference, a plant and what happens to the loop, and what to measure."""

    name: str
    trajectory: Trajectory
    period: float  # s: of the reference (the step's: its duration); eq. (17)'s window unit
    duration: float  # s
    plant: DeaModelParams = field(default_factory=DeaModelParams)
    disturbances: Disturbances = field(default_factory=Disturbances)
    sample_rate: float = 1000.0  # Hz
    step: bool = False  # measured as a step response, not by eq. (17)
    stop_reported: bool = True  # the samples say when an e-stop holds the output

    def run(self, law: ControllerConfig) -> LoopRecord:
        """The loop with ``law`` through this scenario."""
        plant = EventPlant(
            self.plant, disturbances=self.disturbances, reports_stop=self.stop_reported
        )
        silences = self.disturbances.dropout_every > 0.0
        return simulate(
            build_controller(law.kind, law.values, VOLTAGE_MAP),
            self.trajectory,
            self.duration,
            sample_rate=self.sample_rate,
            plant=plant,
            voltage_map=VOLTAGE_MAP,
            latency=dropouts(self.disturbances, self.sample_rate) if silences else None,
        )


def scenarios(perturbed: DeaModelParams) -> list[Scenario]:
    """The regimes run with the defaults (``perturbed``: the perturbed plant's parameters)."""
    sine = SineTrajectory(AMPLITUDE, OFFSET, 1.0)
    return [
        Scenario(
            "saturating step",
            StepTrajectory(STEP_HEIGHT, 0.0, 0.0),
            period=1.5,
            duration=1.5,
            step=True,
        ),
        # at 1 Hz, as long as a sweep's run (default_duration: 3 s)
        Scenario("e-stop", sine, 1.0, default_duration(1.0), disturbances=ESTOP),
        Scenario(
            "e-stop, unreported",
            sine,
            1.0,
            default_duration(1.0),
            disturbances=ESTOP,
            stop_reported=False,
        ),
        Scenario("push", sine, 1.0, default_duration(1.0), disturbances=PUSH),
        Scenario("dropouts", sine, 1.0, default_duration(1.0), disturbances=DROPOUTS),
        Scenario("perturbed plant, 1 Hz", sine, 1.0, default_duration(1.0), plant=perturbed),
        Scenario(
            "perturbed plant, 4 Hz",
            SineTrajectory(AMPLITUDE, OFFSET, 4.0),
            0.25,
            default_duration(0.25),
            plant=perturbed,
        ),
    ]


def paper_scenarios() -> list[Scenario]:
    """1 and 4 Hz sines at the paper's 10 kHz, for its gains."""
    return [
        Scenario(
            f"sine {f:g} Hz at 10 kHz",
            SineTrajectory(AMPLITUDE, OFFSET, f),
            1.0 / f,
            default_duration(1.0 / f),  # as long as the sweep's run of it
            sample_rate=PAPER_SAMPLE_RATE,
        )
        for f in (1.0, 4.0)
    ]


@dataclass(frozen=True)
class RegimeResult:
    """What one law did in one scenario. Errors in % of the reference's range (of the step)."""

    scenario: str
    law: str
    # eq. (17) over the whole periods after the first, as the sweep gives for a recorded run of
    # the scenario; for a step, from its settling on
    e_m: float
    e_rms: float
    saturated: float  # share of samples with the bound or a voltage limit active
    overshoot: float | None = None  # %, of the step
    settling_time: float | None = None  # s into the 2 % band for good (inf: never)
    peak_after: float | None = None  # %: the largest error once the event has ended
    recovery_time: float | None = None  # s after the event into the 2 % band for good


def measure(scenario: Scenario, law: ControllerConfig, record: LoopRecord) -> RegimeResult:
    """The scenario's figures for ``record``."""
    t, x, r = record.time, record.measurement, record.reference
    saturated = float(np.mean(record.saturated))
    if scenario.step:
        step = step_response(t, x, r, 0.0, float(r[-1]))  # from rest at 0 m
        return RegimeResult(
            scenario.name,
            law.label,
            e_m=step.max_error_percent,
            e_rms=step.rms_error_percent,
            saturated=saturated,
            overshoot=step.overshoot,
            settling_time=step.settling_time,
        )
    # eq. (17) as the sweep measures a recorded run of the scenario: the whole periods after
    # the first, the event's included (a push's error is the law's; an e-stop's is the plant's
    # at 0 V, the same under every law, so peak_after and recovery_time tell the laws apart)
    window = whole_periods(t, scenario.period, skip=1)
    e = tracking_errors(x[window], r[window])
    event = scenario.disturbances.event
    if event is None:
        return RegimeResult(
            scenario.name, law.label, e.max_error_percent, e.rms_error_percent, saturated
        )
    recovery = event_recovery(t, x, r, event[1], float(np.ptp(r[window])))
    return RegimeResult(
        scenario.name,
        law.label,
        e.max_error_percent,
        e.rms_error_percent,
        saturated,
        peak_after=recovery.peak_after,
        recovery_time=recovery.recovery_time,
    )


def run_regimes(
    scenario_list: Sequence[Scenario], laws: Sequence[ControllerConfig]
) -> list[tuple[RegimeResult, LoopRecord]]:
    """Every law through every scenario: the figures and the records they came from."""
    results = []
    for scenario in scenario_list:
        for law in laws:
            record = scenario.run(law)
            results.append((measure(scenario, law, record), record))
    return results


def _cell(value: float | None, unit: str = "") -> str:
    if value is None:
        return ""
    if math.isinf(value):
        return "never"
    return f"{value:.3g}{unit}"


def regime_table(results: Sequence[RegimeResult]) -> str:
    """Markdown, one row per scenario and law."""
    lines = [
        "| scenario | law | e_m / e_rms (%) | saturated | overshoot | settling | "
        "peak after | recovery |",
        "|---|---|---|---|---|---|---|---|",
    ]
    for r in results:
        lines.append(
            f"| {r.scenario} | {r.law} | {r.e_m:.2f} / {r.e_rms:.2f} | {r.saturated:.0%} | "
            f"{_cell(r.overshoot, ' %')} | {_cell(r.settling_time, ' s')} | "
            f"{_cell(r.peak_after, ' %')} | {_cell(r.recovery_time, ' s')} |"
        )
    return "\n".join(lines) + "\n"
