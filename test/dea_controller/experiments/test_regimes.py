"""The regimes where PBSMC and PID differ: each scenario does to the loop what it says, the
figures are measured on the run, and each law shows what it guarantees there (PBSMC's
overdamped approach after the amplifier was held, a PID's anti-windup); the command line writes
the table and a figure per scenario."""

from __future__ import annotations

import math
from pathlib import Path

import numpy as np
import pytest
from ament_index_python.packages import get_package_share_directory

from dea_controller.analysis.metrics import SETTLING_BAND
from dea_controller.experiments.regimes import (
    DROPOUTS,
    ESTOP,
    EVENT_END,
    EVENT_START,
    PAPER_SAMPLE_RATE,
    PUSH,
    VOLTAGE_MAP,
    ControllerConfig,
    EventPlant,
    Scenario,
    default_laws,
    dropouts,
    measure,
    paper_gains,
    run_regimes,
)
from dea_controller.experiments.regimes_cli import main
from dea_controller.laws.catalogue import PBSMC, PID
from dea_controller.loop.closed_loop import LoopRecord
from dea_controller.loop.reference import SineTrajectory, StepTrajectory
from dea_controller.recording.parameter_files import read_parameters_file
from dea_plant_sim.disturbances import PARAMETERS as DISTURBANCE_PARAMETERS
from dea_plant_sim.disturbances import Disturbances
from dea_plant_sim.model import DeaModelParams

SINE = SineTrajectory(1e-4, 1.5e-4, 1.0)
PBSMC_LAW, PID_LAW, PID_NO_AW = default_laws()


def test_the_event_plant_holds_0_v_and_pushes_only_within_its_intervals() -> None:
    """Asked for 3 kV throughout: 0 V applied over [0.01, 0.02) s, the command otherwise; a
    push only over its own interval."""
    events = Disturbances(
        push_force=-1e-3,
        push_start=0.005,
        push_duration=0.01,
        estop_start=0.01,
        estop_duration=0.01,
    )
    plant = EventPlant(DeaModelParams(), disturbances=events)
    applied, pushed = [], []
    for _ in range(30):
        plant.step(3000.0, 1e-3)
        applied.append(plant.applied_voltage)
        pushed.append(plant.external_force)
    assert applied[:10] == [3000.0] * 10
    assert applied[10:20] == [0.0] * 10
    assert applied[20:] == [3000.0] * 10
    assert pushed[5:15] == [-1e-3] * 10
    assert pushed[:5] == [0.0] * 5
    assert pushed[15:] == [0.0] * 15


def test_dropouts_leave_the_samples_plant_sim_would_not_take_unanswered() -> None:
    """3 ms of silence every 10 ms from 5 ms, at 1 kHz: samples 5-7 and 15-17 unanswered."""
    silences = Disturbances(dropout_every=0.01, dropout_length=0.003, dropout_start=0.005)
    draw = dropouts(silences, 1000.0)
    draws = [draw() for _ in range(25)]
    missed = [k for k, d in enumerate(draws) if d is None]
    assert missed == [5, 6, 7, 15, 16, 17]


def record(time: np.ndarray, measurement: np.ndarray, reference: np.ndarray) -> LoopRecord:
    n = time.size
    return LoopRecord(
        time=time,
        reference=reference,
        measurement=measurement,
        output=np.zeros(n),
        voltage=np.zeros(n),
        saturated=np.arange(n) < n // 4,
        answered=np.ones(n, dtype=bool),
    )


def test_a_step_is_measured_by_overshoot_and_the_time_into_the_2_percent_band() -> None:
    """A made-up response to a 1 mm step: 10 % overshoot at 0.2 s, within 2 % from 0.5 s on
    (a brief exit at 0.4 s counts: settled means for good); never settling reads inf."""
    t = np.arange(0.0, 1.0, 1e-3)
    x = np.where(t < 0.2, t / 0.2 * 1e-3, 1.1e-3)
    x[t >= 0.3] = 1.01e-3
    x[(t >= 0.4) & (t < 0.5)] = 1.03e-3
    x[t >= 0.5] = 1.0e-3
    scenario = Scenario("step", StepTrajectory(1e-3, 0.0), 1.0, 1.0, step=True)
    result = measure(scenario, PID_LAW, record(t, x, np.full_like(t, 1e-3)))
    assert result.overshoot == pytest.approx(10.0, rel=1e-3)
    assert result.settling_time == pytest.approx(0.5)
    assert result.saturated == pytest.approx(0.25)
    never = measure(scenario, PID_LAW, record(t, np.zeros_like(t), np.full_like(t, 1e-3)))
    assert math.isinf(never.settling_time or 0.0)


def test_an_event_is_measured_after_it_ends_and_eq17_as_the_sweep_takes_it() -> None:
    """e-stop over 1.25-1.75 s: eq. (17) over the whole periods after the first (1-3 s), as
    the sweep gives for a recorded run, the event included; the peak after the event and the
    time back into the 2 % band are measured from its end."""
    t = np.linspace(0.0, 3.0, 3001)
    r = np.array([SINE.sample(s).position for s in t])
    x = r.copy()
    x[(t >= EVENT_START) & (t < EVENT_END)] -= 80e-6  # the event: 40 % of the 200 um range
    late = (t >= EVENT_END) & (t < 1.85)
    x[late] = r[late] - 50e-6  # 25 %, for 0.1 s after it
    x[t >= 2.5] += 3e-6  # 1.5 %, within the 2 % band
    scenario = Scenario("e-stop", SINE, 1.0, 3.0, disturbances=ESTOP)
    result = measure(scenario, PBSMC_LAW, record(t, x, r))
    assert result.e_m == pytest.approx(40.0, rel=1e-3)
    assert result.peak_after == pytest.approx(25.0, rel=1e-3)
    assert result.recovery_time == pytest.approx(0.1, abs=1e-3)
    before = measure(Scenario("none", SINE, 1.0, 3.0), PBSMC_LAW, record(t, x, r))
    assert before.peak_after is None


def e_stop_overshoots(laws: list[ControllerConfig], *, reported: bool = False) -> dict[str, float]:
    """Per law: its largest excursion above the reference after an e-stop, as a share of the
    reference's range; the samples say the output is stopped if ``reported``."""
    scenario = Scenario("e-stop", SINE, 1.0, 3.0, disturbances=ESTOP, stop_reported=reported)
    overshoots = {}
    for result, rec in run_regimes([scenario], laws):
        after = rec.time >= EVENT_END
        excess = float(np.max(rec.measurement[after] - rec.reference[after]))
        overshoots[result.law] = excess / (2 * SINE.amplitude)
    return overshoots


def test_after_an_e_stop_it_never_saw_pbsmc_approaches_the_reference_overdamped() -> None:
    """The amplifier held at 0 V for 0.5 s while the laws kept running. PBSMC's proxy, bound
    by F, approaches the reference with time constant lambda, and the plant follows it through
    the coupling (kp, ki, kd): the slower lambda is against the coupling, the less the plant
    overshoots, under the 2 % band at 20 ms (at 3.5 ms the coupling's own overshoot shows). A
    PID without anti-windup, its integrator wound up over the half second, overshoots by more
    than half the range; with anti-windup by less than a fifth of that."""
    coupling = {"kp": 43.6, "ki": 1.75e4, "kd": 0.175, "force_bound": VOLTAGE_MAP.max_force}
    fast = ControllerConfig("PBSMC, lambda 3.5 ms", PBSMC, {**coupling, "lambda_": 3.5e-3})
    slow = ControllerConfig("PBSMC, lambda 20 ms", PBSMC, {**coupling, "lambda_": 2e-2})
    overshoots = e_stop_overshoots([fast, slow, PID_LAW, PID_NO_AW])
    assert overshoots[slow.label] < SETTLING_BAND < overshoots[fast.label]
    assert overshoots[PID_NO_AW.label] > 0.5
    assert overshoots[PID_LAW.label] < overshoots[PID_NO_AW.label] / 5


def test_an_e_stop_the_samples_report_leaves_no_law_wound_up() -> None:
    """The same stop, its samples flagged (as plant_sim's and the driver's are): the laws rest
    on them and restart after it. The PID without anti-windup, which wound up to more than half
    the range's overshoot, now overshoots less than a third as much and is back in the 2 %
    band within 0.1 s; the PID with anti-windup overshoots less than unreported."""
    laws = [PBSMC_LAW, PID_LAW, PID_NO_AW]
    unreported = e_stop_overshoots(laws)
    reported = e_stop_overshoots(laws, reported=True)
    assert reported[PID_NO_AW.label] < unreported[PID_NO_AW.label] / 3
    assert reported[PID_LAW.label] < unreported[PID_LAW.label]
    scenario = Scenario("e-stop", SINE, 1.0, 3.0, disturbances=ESTOP)
    result = measure(scenario, PID_NO_AW, scenario.run(PID_NO_AW))
    assert result.recovery_time is not None
    assert result.recovery_time < 0.1


def test_a_push_against_the_actuator_is_rejected_by_every_law_once_it_ends() -> None:
    """A 3 mN pull for 0.5 s: each law's error is back within the 2 % band within 0.1 s of
    its end; without the push none of them errs as much (the push is what the figure shows)."""
    push = Scenario("push", SINE, 1.0, 3.0, disturbances=PUSH)
    calm = Scenario("calm", SINE, 1.0, 3.0)
    for law in default_laws():
        pushed = measure(push, law, push.run(law))
        assert pushed.recovery_time is not None, law
        assert pushed.recovery_time < 0.1, law
        rec = calm.run(law)
        during = (rec.time >= EVENT_START) & (rec.time < EVENT_END)
        calm_peak = float(np.max(np.abs(rec.measurement - rec.reference)[during]))
        assert calm_peak / (2 * SINE.amplitude) * 100 < (pushed.peak_after or 0.0), law


def test_the_papers_gains_keep_their_unit_free_ratios_and_f_is_the_amplifiers_force() -> None:
    """lambda, ki/kp, kd/kp of both laws as the paper gives them; PBSMC's F at the force of
    max_voltage, kp at F / 0.8 mm (the paper's F/kp)."""
    gains = paper_gains()
    pbsmc, pid = gains[PBSMC], gains[PID]
    assert pbsmc["lambda_"] == 1e-4
    assert pbsmc["force_bound"] == VOLTAGE_MAP.max_force
    assert pbsmc["kp"] == pytest.approx(VOLTAGE_MAP.max_force / 0.8e-3)
    assert pbsmc["ki"] / pbsmc["kp"] == pytest.approx(440.0)
    assert pbsmc["kd"] / pbsmc["kp"] == pytest.approx(2e-4)
    assert pid["ki"] / pid["kp"] == pytest.approx(50 / 1.2)
    assert pid["kp"] / pbsmc["kp"] == pytest.approx(1.2 / 0.5)


def test_the_command_line_writes_the_table_and_a_figure_per_scenario(
    tmp_path: Path, capsys: pytest.CaptureFixture[str]
) -> None:
    """Given a parameter file (as tune_gains writes), its gains replace the defaults: a PID
    ten times too soft shows in the table; the paper's scenarios left out for time."""
    params = tmp_path / "gains.yaml"
    params.write_text("pid_controller:\n  ros__parameters:\n    kp: 12.0\n    ki: 1.0e4\n")
    assert (
        main(["--output", str(tmp_path / "out"), "--params-file", str(params), "--skip-paper"]) == 0
    )
    table = (tmp_path / "out" / "regimes.md").read_text()
    assert table.count("| saturating step |") == 3
    assert "PID, no anti-windup" in table
    figures = sorted(p.name for p in (tmp_path / "out").glob("regime_*.png"))
    assert len(figures) == 7
    assert "regime_e_stop.png" in figures
    out = capsys.readouterr().out
    assert "regimes:" in out


def test_a_parameter_file_without_a_controller_section_is_refused(tmp_path: Path) -> None:
    params = tmp_path / "plant.yaml"
    params.write_text("plant_sim:\n  ros__parameters:\n    k: 30.0\n")
    with pytest.raises(SystemExit):
        main(["--output", str(tmp_path / "out"), "--params-file", str(params)])
    assert not (tmp_path / "out").exists()


def test_the_law_runs_with_the_values_it_is_given() -> None:
    """A ControllerConfig's values reach the controller: a PID with ki 0 cannot hold a step's
    steady state against the membrane's stiffness, the default one can."""
    step = Scenario("step", StepTrajectory(0.1e-3, 0.0), 0.5, 0.5, step=True)
    soft = ControllerConfig("PID, P and D only", PID, {"ki": 0.0})
    results = {r.law: r for r, _ in run_regimes([step], [PID_LAW, soft])}
    assert math.isinf(results[soft.label].settling_time or 0.0)
    assert results[PID_LAW.label].settling_time is not None
    assert results[PID_LAW.label].settling_time < 0.5


@pytest.mark.parametrize(
    ("file", "disturbances"),
    [("push.yaml", PUSH), ("estop.yaml", ESTOP), ("dropouts.yaml", DROPOUTS)],
)
def test_the_shipped_parameter_files_record_the_same_regimes(
    file: str, disturbances: Disturbances
) -> None:
    """plant_sim's push.yaml, estop.yaml and dropouts.yaml (for ``sweep --params-file``) are
    the regimes the ROS-free table runs, so a recorded run and the table see the same events."""
    share = Path(get_package_share_directory("dea_plant_sim"))
    values = read_parameters_file(share / "config" / file)["plant_sim"]
    defaults = {spec.name: spec.default for spec in DISTURBANCE_PARAMETERS}
    assert Disturbances.from_parameters({**defaults, **values}) == disturbances


def test_the_shipped_paper_gains_file_is_the_paper_regime() -> None:
    """paper_gains_10khz.yaml (for ``sweep --params-file``) gives both nodes the gains of
    paper_gains() and plant_sim the paper's 10 kHz."""
    share = Path(get_package_share_directory("dea_controller"))
    sections = read_parameters_file(share / "config" / "paper_gains_10khz.yaml")
    gains = paper_gains()
    assert sections["plant_sim"] == {"sample_rate": PAPER_SAMPLE_RATE}
    assert sections["pbsmc_controller"] == pytest.approx(gains[PBSMC], rel=1e-12)
    assert sections["pid_controller"] == pytest.approx(gains[PID], rel=1e-12)
