"""e_m and e_rms of eq. (17) from a recorded bag (ROS-free).

What is compared: every ``dea/displacement`` sample (the measured y_a, deduplicated by stamp:
a lockstep plant re-sends a sample whose command is late) against the reference y_r at the same
stamp. The reference topic carries position and velocity at 100 Hz by default; y_r between two
of its samples is the cubic Hermite interpolation on them, which is exactly what the controllers
track (:mod:`dea_controller.loop.reference_buffer`), so y_r is the reference the loop was given.

The window is the same for every controller (:func:`dea_controller.analysis.metrics.whole_periods`):
time is measured from the reference's first sample (trajectory time 0), and the errors are taken
over the whole periods of the reference after the first period the loop ran. The period is read
from the reference generator's parameters recorded in the bag; for a bag without them (e.g.
``ros2 bag record``) it is estimated from the reference's mid-level crossings, or given.
"""

from __future__ import annotations

import math
from collections.abc import Mapping
from dataclasses import asdict, dataclass
from pathlib import Path
from typing import Any, Protocol

import numpy as np
from scipy.interpolate import CubicHermiteSpline

from dea_controller.analysis.metrics import (
    event_recovery,
    step_response,
    tracking_errors,
    whole_periods,
)
from dea_controller.analysis.ringing import Ringing, ringing
from dea_controller.laws.catalogue import CONTROLLER_OF_EXECUTABLE
from dea_controller.recording.bag_reader import BagContents, BagError, node_parameters, read_bag
from dea_interfaces.contract import (
    APPLIED_VOLTAGE_TOPIC,
    CONTROLLER_STATE_TOPIC,
    DISPLACEMENT_TOPIC,
    REFERENCE_TOPIC,
    TRACKING_ERRORS_TOPIC,
    VOLTAGE_COMMAND_TOPIC,
    absolute,
)
from dea_plant_sim.disturbances import PARAMETERS as DISTURBANCE_PARAMETERS
from dea_plant_sim.disturbances import Disturbances

# the loop's topics as a bag recorded at the root namespace names them
DISPLACEMENT = absolute(DISPLACEMENT_TOPIC)
REFERENCE = absolute(REFERENCE_TOPIC)
CONTROLLER_STATE = absolute(CONTROLLER_STATE_TOPIC)
VOLTAGE_COMMAND = absolute(VOLTAGE_COMMAND_TOPIC)
APPLIED_VOLTAGE = absolute(APPLIED_VOLTAGE_TOPIC)
TRACKING_ERRORS = absolute(TRACKING_ERRORS_TOPIC)
STAMP_FIELDS = ("header.stamp.sec", "header.stamp.nanosec")


@dataclass(frozen=True)
class BagMetrics:
    """Eq. (17) for one bag, with what it was computed on."""

    bag: str
    controller: str  # "pbsmc", "pid", "open_loop" or "unknown"
    waveform: str  # "sine", "triangle", ... or "unknown"
    period: float  # s, of the reference
    period_source: str  # "parameters", "given", "estimated" or "step" (the run's span)
    window_start: float  # s of trajectory time
    window_end: float  # s
    e_m: float  # %
    e_rms: float  # %
    samples: int  # displacement samples in the window
    messages: dict[str, int]  # topic -> messages in the bag
    ringing: Ringing | None = None  # of the voltage commands in the window, if asked for
    ringing_error: str | None = None  # why they could not be scored, if asked for
    # a step reference: overshoot (% of the step) and 2 % settling (s after the step); e_m and
    # e_rms are then in % of the step, from the settling on
    overshoot: float | None = None
    settling_time: float | None = None
    # an e-stop or a push (plant_sim's recorded parameters), s of trajectory time, and the
    # recovery after it: peak error (% of the reference's range), s into the 2 % band for good
    event: tuple[float, float] | None = None
    peak_after: float | None = None
    recovery_time: float | None = None

    def as_dict(self) -> dict[str, Any]:
        """JSON-ready fields."""
        return asdict(self)


class ResponseFigures(Protocol):
    """A run's step and event figures (:class:`BagMetrics`, the sweep's results)."""

    @property
    def overshoot(self) -> float | None:
        """%, of a step."""

    @property
    def settling_time(self) -> float | None:
        """Time (s) after a step into its 2 % band for good."""

    @property
    def peak_after(self) -> float | None:
        """%, of the reference's range: the largest error after an e-stop or a push."""

    @property
    def recovery_time(self) -> float | None:
        """Time (s) after the event into the 2 % band for good."""


def response_notes(figures: ResponseFigures) -> list[str]:
    """A step's overshoot and settling, an event's peak and recovery, as text (those it has)."""
    notes = []
    if figures.overshoot is not None and figures.settling_time is not None:
        notes.append(f"overshoot {figures.overshoot:.2f} %, settling {figures.settling_time:.3f} s")
    if figures.peak_after is not None and figures.recovery_time is not None:
        notes.append(
            f"peak after the event {figures.peak_after:.1f} %, "
            f"recovery {figures.recovery_time:.3f} s"
        )
    return notes


def stamps_ns(fields: Mapping[str, np.ndarray]) -> np.ndarray:
    """Header stamps in ns from decoded ``header.stamp.sec`` / ``nanosec`` columns."""
    sec = fields["header.stamp.sec"].astype(np.int64)
    return sec * 1_000_000_000 + fields["header.stamp.nanosec"].astype(np.int64)


def _unique_in_time(t: np.ndarray, *columns: np.ndarray) -> tuple[np.ndarray, ...]:
    """Sort by stamp and keep the first sample of each stamp."""
    order = np.argsort(t, kind="stable")
    t = t[order]
    keep = np.concatenate(([True], np.diff(t) > 0)) if t.size else np.zeros(0, dtype=bool)
    return (t[keep], *(c[order][keep] for c in columns))


def estimate_period(t: np.ndarray, position: np.ndarray) -> float:
    """Period (s) of a periodic reference: median time between upward mid-level crossings."""
    mid = 0.5 * (float(np.max(position)) + float(np.min(position)))
    below = position[:-1] < mid
    up = np.flatnonzero(below & (position[1:] >= mid))
    if up.size < 2:
        msg = (
            "cannot estimate the reference's period (fewer than two upward crossings of its "
            "mid-level): give the period (--period)"
        )
        raise BagError(msg)
    fraction = (mid - position[up]) / (position[up + 1] - position[up])
    crossings = t[up] + fraction * (t[up + 1] - t[up])
    return float(np.median(np.diff(crossings)))


def _recorded_reference(contents: BagContents) -> tuple[str, float | None]:
    """(waveform, period in s or None) from the reference generator's recorded parameters."""
    params = node_parameters(contents).get("reference_generator")
    if not params:
        return "unknown", None
    waveform = str(params.get("waveform", "unknown"))
    if waveform == "sine" and float(params.get("frequency", 0.0)) > 0.0:
        return waveform, 1.0 / float(params["frequency"])
    if waveform == "triangle" and float(params.get("period", 0.0)) > 0.0:
        return waveform, float(params["period"])
    return waveform, None


def _recorded_step(contents: BagContents) -> tuple[float, float] | None:
    """(step_time s, height m) of a step reference, from the generator's recorded parameters."""
    params = node_parameters(contents).get("reference_generator") or {}
    if params.get("waveform") != "step":
        return None
    return float(params.get("step_time", 0.0)), float(params.get("amplitude", 0.0))


def _recorded_event(contents: BagContents) -> tuple[float, float] | None:
    """(start, end) s of plant time of plant_sim's recorded e-stop or push, if any."""
    params = node_parameters(contents).get("plant_sim")
    if not params:
        return None
    defaults = {spec.name: spec.default for spec in DISTURBANCE_PARAMETERS}
    known = {name: params[name] for name in defaults if name in params}
    try:
        return Disturbances.from_parameters({**defaults, **known}).event
    except (TypeError, ValueError):
        return None  # a bag of another version of plant_sim: no event to measure against


def _controller(contents: BagContents) -> str:
    if contents.custom_data.get("controller"):
        return contents.custom_data["controller"]
    nodes = node_parameters(contents)
    found = [name for node, name in CONTROLLER_OF_EXECUTABLE.items() if node in nodes]
    return found[0] if len(found) == 1 else "unknown"


@dataclass(frozen=True)
class RunSeries:
    """One recorded run as aligned arrays: what eq. (17) and the figures are computed on.

    ``time`` is s of trajectory time (from the first reference sample), one entry per
    displacement sample within the reference's span; ``reference`` is the cubic Hermite
    interpolation of the recorded reference at those instants (the trajectory the controller
    tracked); ``window`` marks the whole periods that eq. (17) measures (for a step: every
    sample, the step measured by :func:`~dea_controller.analysis.metrics.step_response`).
    """

    bag: str
    controller: str
    waveform: str
    period: float  # s
    period_source: str
    time: np.ndarray  # s
    displacement: np.ndarray  # m
    reference: np.ndarray  # m
    window: np.ndarray  # bool
    voltage: np.ndarray | None  # V, the command answering each sample (NaN: none); if asked
    messages: dict[str, int]
    step: tuple[float, float] | None = None  # (s, m): a step reference's time and height
    event: tuple[float, float] | None = None  # s, s: plant_sim's e-stop or push

    @property
    def frequency(self) -> float:
        """Hz, of the reference."""
        return 1.0 / self.period


def _tracking_columns(
    path: Path, contents: BagContents
) -> tuple[tuple[np.ndarray, np.ndarray], tuple[np.ndarray, np.ndarray, np.ndarray]]:
    """(stamps ns, displacement m) and (stamps ns, reference m, m/s), each unique in time."""
    for topic in (DISPLACEMENT, REFERENCE):
        if topic not in contents.fields:
            msg = f"{path}: the bag has no {topic} topic (it has: {', '.join(contents.counts)})"
            raise BagError(msg)
        if contents.fields[topic]["position"].size == 0:
            msg = f"{path}: the bag has no {topic} messages"
            raise BagError(msg)
    disp = contents.fields[DISPLACEMENT]
    ref = contents.fields[REFERENCE]
    t_y, y_a = _unique_in_time(stamps_ns(disp), disp["position"].astype(float))
    t_r, r_pos, r_vel = _unique_in_time(
        stamps_ns(ref), ref["position"].astype(float), ref["velocity"].astype(float)
    )
    for topic, columns in ((DISPLACEMENT, (y_a,)), (REFERENCE, (r_pos, r_vel))):
        bad = int(sum(np.count_nonzero(~np.isfinite(c)) for c in columns))
        if bad:
            msg = f"{path}: {bad} non-finite values on {topic}: eq. (17) cannot be computed"
            raise BagError(msg)
    if t_r.size < 2:
        msg = f"{path}: one reference sample is not a trajectory to measure against"
        raise BagError(msg)
    return (t_y, y_a), (t_r, r_pos, r_vel)


def _period(
    given: float | None, recorded: float | None, ref_t: np.ndarray, r_pos: np.ndarray
) -> tuple[float, str]:
    """The reference's period (s) and where it came from: given, the parameters, estimated."""
    if given is not None:
        if not (math.isfinite(given) and given > 0.0):
            msg = f"period must be positive, got {given}"
            raise BagError(msg)
        return given, "given"
    if recorded is not None:
        return recorded, "parameters"
    return estimate_period(ref_t, r_pos), "estimated"


def _voltage_at(contents: BagContents, t_y: np.ndarray) -> np.ndarray:
    """The voltage command answering each sample stamped ``t_y`` (ns); NaN where none did."""
    voltage = np.full(t_y.size, np.nan)
    cmd = contents.fields.get(VOLTAGE_COMMAND)
    if cmd is not None and cmd["voltage"].size:
        # a command carries the stamp of the sample it answers
        t_v, v = _unique_in_time(stamps_ns(cmd), cmd["voltage"].astype(float))
        index = np.clip(np.searchsorted(t_v, t_y), 0, t_v.size - 1)
        matched = t_v[index] == t_y
        voltage[matched] = v[index[matched]]
    return voltage


def run_series(
    path: Path, period: float | None = None, skip: int = 1, *, with_voltage: bool = False
) -> RunSeries:
    """The run recorded in the bag at ``path``, aligned (see :class:`RunSeries`).

    ``period`` (s) overrides the reference period recorded in the bag; ``with_voltage`` also
    decodes the voltage commands. Raises :class:`~dea_controller.recording.bag_reader.BagError` (a
    ValueError) with the reason for a bag that is not finished, lacks the displacement or
    reference topic or their samples, or has no whole period to measure.
    """
    if skip < 0:
        msg = f"skip must be >= 0 whole periods, got {skip}"
        raise BagError(msg)
    wanted = {
        DISPLACEMENT: (*STAMP_FIELDS, "position"),
        REFERENCE: (*STAMP_FIELDS, "position", "velocity"),
    }
    if with_voltage:
        wanted[VOLTAGE_COMMAND] = (*STAMP_FIELDS, "voltage")
    contents = read_bag(path, wanted)
    (t_y, y_a), (t_r, r_pos, r_vel) = _tracking_columns(path, contents)
    origin = int(t_r[0])
    ref_t = (t_r - origin) * 1e-9
    waveform, recorded = _recorded_reference(contents)
    step = _recorded_step(contents)
    t = (t_y - origin) * 1e-9
    # plant_sim's times count from its first sample (lockstep: trajectory time 0; on the wall
    # clock, to within a sample, from the first one recorded)
    event = _recorded_event(contents)
    if event is not None:
        event = (event[0] + float(t[0]), event[1] + float(t[0]))
    covered = (t >= ref_t[0]) & (t <= ref_t[-1])
    if not np.any(covered):
        msg = f"{path}: no displacement sample falls within the reference's time span"
        raise BagError(msg)
    t, y_a, t_y = t[covered], y_a[covered], t_y[covered]
    if step is not None:  # no period: the whole run is the step's response
        period, source = (period or float(t[-1] - t[0]) or 1.0), "step"
        window = np.ones(t.size, dtype=bool)
    else:
        period, source = _period(period, recorded, ref_t, r_pos)
        try:
            window = whole_periods(t, period, skip)
        except ValueError as error:
            raise BagError(f"{path}: {error}") from error
    return RunSeries(
        bag=str(path),
        controller=_controller(contents),
        waveform=waveform,
        period=float(period),
        period_source=source,
        time=t,
        displacement=y_a,
        reference=CubicHermiteSpline(ref_t, r_pos, r_vel)(t),
        window=window,
        voltage=_voltage_at(contents, t_y) if with_voltage else None,
        messages=dict(contents.counts),
        step=step,
        event=event,
    )


def run_ringing(run: RunSeries) -> Ringing:
    """The ringing of a run's voltage commands over eq. (17)'s window (see ``ringing``).

    Raises BagError for a run read without its voltage, or whose window cannot be scored (no
    command answered a sample in it, too few samples).
    """
    if run.voltage is None:
        msg = f"{run.bag}: read without its voltage commands (with_voltage=True)"
        raise BagError(msg)
    window = run.window
    try:
        return ringing(run.time[window], run.voltage[window], run.frequency)
    except ValueError as error:
        raise BagError(f"{run.bag}: no ringing score: {error}") from error


def live_errors(path: Path) -> tuple[float, float] | None:
    """(e_m, e_rms) % of the bag's last ``dea/tracking_errors``, or None if it has none.

    That message is the window of the run's tracking_monitor at its end.
    """
    contents = read_bag(path, {TRACKING_ERRORS: ("period_index", "e_m", "e_rms")})
    errors = contents.fields.get(TRACKING_ERRORS)
    if not errors or errors["period_index"].size == 0:
        return None
    last = int(np.argmax(errors["period_index"]))
    return float(errors["e_m"][last]), float(errors["e_rms"][last])


def bag_metrics(
    path: Path, period: float | None = None, skip: int = 1, *, with_ringing: bool = False
) -> BagMetrics:
    """e_m and e_rms (eq. 17) of the run recorded in the bag at ``path`` (see :func:`run_series`).

    ``period`` (s) overrides the reference period recorded in the bag; ``with_ringing`` also
    scores the voltage commands for ringing (:func:`run_ringing`; a run whose commands cannot be
    scored keeps its e_m and e_rms, with the reason in ``ringing_error``). Raises
    :class:`~dea_controller.recording.bag_reader.BagError` (a ValueError) with the reason for a
    bag that cannot be measured.
    """
    run = run_series(path, period, skip, with_voltage=with_ringing)
    e_m, e_rms, figures = run_errors(run)
    ringing, ringing_error = None, None
    if with_ringing:
        try:
            ringing = run_ringing(run)
        except BagError as error:
            ringing_error = str(error)
    return BagMetrics(
        bag=run.bag,
        controller=run.controller,
        waveform=run.waveform,
        period=run.period,
        period_source=run.period_source,
        window_start=float(run.time[run.window][0]),
        window_end=float(run.time[run.window][-1]),
        e_m=e_m,
        e_rms=e_rms,
        samples=int(np.count_nonzero(run.window)),
        messages=run.messages,
        ringing=ringing,
        ringing_error=ringing_error,
        **figures,
    )


def run_errors(run: RunSeries) -> tuple[float, float, dict[str, Any]]:
    """(e_m %, e_rms %, the step's or the event's figures) of a run (see :class:`BagMetrics`).

    Eq. (17) over the window; for a step, in % of the step from its settling on, with its
    overshoot and settling time; after an e-stop or a push, the peak error and the recovery.
    Raises BagError for a run that cannot be measured.
    """
    window = run.window
    x, r = run.displacement[window], run.reference[window]
    figures: dict[str, Any] = {"event": run.event}
    try:
        if run.step is not None:
            step = step_response(run.time[window], x, r, *run.step)
            e_m, e_rms = step.max_error_percent, step.rms_error_percent
            figures |= {"overshoot": step.overshoot, "settling_time": step.settling_time}
        else:
            errors = tracking_errors(x, r)
            e_m, e_rms = errors.max_error_percent, errors.rms_error_percent
        if run.event is not None and run.event[1] < run.time[-1]:
            span = float(np.ptp(r)) if run.step is None else abs(run.step[1])
            recovery = event_recovery(run.time, run.displacement, run.reference, run.event[1], span)
            figures |= {
                "peak_after": recovery.peak_after,
                "recovery_time": recovery.recovery_time,
            }
    except ValueError as error:  # e.g. a window the recorded samples do not reach
        msg = f"{run.bag}: {error} (window of {np.count_nonzero(window)} samples)"
        raise BagError(msg) from error
    return e_m, e_rms, figures
