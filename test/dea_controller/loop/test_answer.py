"""The per-sample decision a controller node and the ROS-free closed loop share."""

from __future__ import annotations

import math

import pytest

from dea_controller.laws.base import ControllerTerms
from dea_controller.laws.catalogue import PID
from dea_controller.loop.answer import InputLimits, InputStatus, SampleAnswerer
from dea_controller.loop.law_builders import build_controller
from dea_controller.loop.reference import ReferenceSample
from dea_controller.loop.voltage_map import VoltageMap
from dea_interfaces.msg import ControllerState

MS = 1_000_000  # ns


class Recording:
    """A law that returns what it is told to and records its calls."""

    kind = "recording"

    def __init__(self, outputs: list[float | Exception]) -> None:
        self.outputs = outputs
        self.steps: list[tuple[float, float, float]] = []
        self.resets = 0

    def reset(self) -> None:
        self.resets += 1

    def step(self, reference: float, measurement: float, dt: float) -> float:
        self.steps.append((reference, measurement, dt))
        out = self.outputs.pop(0)
        if isinstance(out, Exception):
            raise out
        return out

    @property
    def terms(self) -> ControllerTerms:
        return ControllerTerms()


def answerer(outputs: list[float | Exception], **limits: float) -> SampleAnswerer:
    law = Recording(outputs)
    answerer = SampleAnswerer(law, VoltageMap(), InputLimits(**limits))
    for k in range(0, 20):
        answerer.add_reference(k * MS, ReferenceSample(1e-4, 0.0, 0.0))
    return answerer


def test_the_status_flags_are_the_controller_state_messages() -> None:
    assert InputStatus.MEASUREMENT_REJECTED == ControllerState.MEASUREMENT_REJECTED
    assert InputStatus.REFERENCE_REJECTED == ControllerState.REFERENCE_REJECTED
    assert InputStatus.REFERENCE_MISSING == ControllerState.REFERENCE_MISSING
    assert InputStatus.OUTPUT_STOPPED == ControllerState.OUTPUT_STOPPED
    assert InputStatus.OK == ControllerState.INPUT_OK


def test_the_first_sample_restarts_the_law_at_zero_and_the_next_steps_by_the_stamps_dt() -> None:
    a = answerer([0.002])
    first = a.answer(0, 1e-5)
    assert first is not None
    assert (first.output, first.voltage, first.dt) == (0.0, 0.0, 0.0)
    second = a.answer(MS, 2e-5)
    assert second is not None
    assert second.output == 0.002
    assert a.controller.steps == [(1e-4, 2e-5, pytest.approx(1e-3))]  # type: ignore[attr-defined]
    assert second.voltage == VoltageMap().voltage(0.002)[0]


def test_a_sample_not_newer_than_the_last_answered_gets_no_answer() -> None:
    a = answerer([0.002, 0.003])
    a.answer(0, 0.0)
    a.answer(2 * MS, 0.0)
    assert a.answer(2 * MS, 0.0) is None
    assert a.answer(MS, 0.0) is None


def test_a_rejected_measurement_holds_the_output_and_is_counted() -> None:
    a = answerer([0.002])
    a.answer(0, 0.0)
    a.answer(MS, 0.0)
    for k, bad in enumerate((math.nan, 0.5, -math.inf), start=2):
        held = a.answer(k * MS, bad)
        assert held is not None
        assert held.output == 0.002
        assert held.status == InputStatus.MEASUREMENT_REJECTED
    assert a.rejected == 3


def test_an_invalid_reference_is_replaced_by_the_last_valid_one_and_flagged() -> None:
    a = SampleAnswerer(Recording([0.001]), VoltageMap(), InputLimits())
    a.add_reference(0, ReferenceSample(1e-4, 0.0, 0.0))
    a.add_reference(MS, ReferenceSample(math.nan, 0.0, 0.0))
    a.answer(0, 0.0)
    answer = a.answer(MS, 0.0)
    assert answer is not None
    assert answer.reference == 1e-4
    assert answer.status & InputStatus.REFERENCE_REJECTED


def test_no_reference_for_the_stamp_holds_the_nearest_and_says_it_was_missing() -> None:
    a = SampleAnswerer(Recording([]), VoltageMap(), InputLimits())
    a.add_reference(5 * MS, ReferenceSample(2e-4, 0.0, 0.0))
    answer = a.answer(MS, 0.0)
    assert answer is not None
    assert answer.reference == 2e-4
    assert answer.status == InputStatus.REFERENCE_MISSING


def test_a_law_that_refuses_or_returns_a_non_finite_output_holds_the_last_output() -> None:
    a = answerer([0.002, ValueError("outside the model"), math.nan, math.inf])
    a.answer(0, 0.0)
    a.answer(MS, 0.0)
    outputs = [a.answer(k * MS, 0.0) for k in (2, 3, 4)]
    assert [o.output for o in outputs if o is not None] == [0.002, 0.002, 0.002]
    assert a.law_log.total == 1  # the refusal; non-finite outputs are held silently


def test_a_sample_taken_with_the_output_stopped_rests_the_law_and_the_next_restarts_it() -> None:
    """Flagged samples: 0 N (the lowest voltage), the flag in the status, no step of the law;
    the first unflagged sample after them restarts it (0 N, dt 0), the next steps by 1 ms."""
    a = answerer([0.002, 0.003, 0.004])
    a.answer(0, 1e-5)
    assert a.answer(1 * MS, 1e-5).output == 0.002  # type: ignore[union-attr]
    for k in (2, 3, 4):
        stopped = a.answer(k * MS, 2e-5, output_stopped=True)
        assert stopped is not None
        assert (stopped.output, stopped.voltage, stopped.dt) == (0.0, 0.0, 0.0)
        assert stopped.status == InputStatus.OUTPUT_STOPPED
    law = a.controller
    assert isinstance(law, Recording)
    assert len(law.steps) == 1
    restarted = a.answer(5 * MS, 1e-5)
    assert restarted is not None
    assert (restarted.output, restarted.dt, restarted.status) == (0.0, 0.0, InputStatus.OK)
    assert law.resets == 5  # the first sample, each stopped one, the restart
    assert a.answer(6 * MS, 1e-5).output == 0.003  # type: ignore[union-attr]
    assert law.steps[-1][2] == pytest.approx(1e-3)


def test_nothing_wound_up_before_or_during_a_stop_acts_after_it() -> None:
    """A PID without anti-windup wound up by a large error, then stopped samples: from the
    release on it answers exactly as a fresh one whose first sample is the release's."""

    def fresh() -> SampleAnswerer:
        law = build_controller(PID, {"anti_windup": False}, VoltageMap())
        a = SampleAnswerer(law, VoltageMap(), InputLimits())
        for k in range(0, 40):
            a.add_reference(k * MS, ReferenceSample(1e-4, 0.0, 0.0))
        return a

    wound, clean = fresh(), fresh()
    for k in range(10):
        wound.answer(k * MS, 0.0)  # 0.1 mm short: the integral grows
    for k in range(10, 20):
        wound.answer(k * MS, 0.0, output_stopped=True)
    after = [(20 + k, 2e-5 * k) for k in range(15)]
    got = [wound.answer(k * MS, x) for k, x in after]
    want = [clean.answer(k * MS, x) for k, x in after]
    assert [g.voltage for g in got if g] == [w.voltage for w in want if w]
    assert any(w.voltage > 0 for w in want if w)


def test_a_gap_longer_than_max_dt_restarts_the_law() -> None:
    a = answerer([0.002], max_dt=0.005)
    a.answer(0, 0.0)
    a.answer(MS, 0.0)
    restarted = a.answer(10 * MS, 0.0)
    assert restarted is not None
    assert (restarted.output, restarted.dt) == (0.0, 0.0)
    assert a.controller.resets == 2  # type: ignore[attr-defined]


@pytest.mark.parametrize(
    "limits",
    [
        {"measurement_min": 0.01, "measurement_max": 0.0},
        {"reference_min": math.nan},
        {"max_dt": 0.0},
    ],
)
def test_inconsistent_limits_are_refused_with_the_reason(limits: dict[str, float]) -> None:
    with pytest.raises(ValueError, match="must be"):
        InputLimits(**limits)
