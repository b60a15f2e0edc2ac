"""The paper's Table 3 experiment as a list of runs, and its summary tables (ROS-free).

A sweep is every controller at every frequency of the reference: by default the paper's
``open_loop``, ``pid`` and ``pbsmc`` on sines of 0.1, 0.5, 1 and 4 Hz (Table 3), or on
triangles of period 12 s and 1.2 s (Fig. 10). Each run lasts long enough for the errors to be
measured over whole periods after the first: two periods at 0.1 Hz, three at 0.5 and 1 Hz, and
in any case at least 2 s of samples after the first period (nine periods at 4 Hz). A sweep
of ``step`` references runs every controller once through the step the reference generator's
parameters give (``config/saturating_step.yaml``: the saturating step of the regimes), and
measures its overshoot and settling.

On the wall clock a sweep can repeat every run (``repetitions``): the repetitions are
summarised per controller and frequency, median and worst, against the same run in lockstep
(:func:`repetition_rows`), with how many of them rang (:mod:`dea_controller.analysis.ringing`)
and how many kept time: a run whose loop answered fewer than ``KEPT_TIME`` of its samples
within one period (by the plant's or driver's own count) measures the machine it ran on as
much as the law, and the worst of the runs that kept time is given against lockstep apart.
"""

from __future__ import annotations

import math
import statistics
from collections.abc import Iterable, Mapping, Sequence
from dataclasses import asdict, dataclass
from typing import Any

from dea_controller.analysis.bag_metrics import (
    CONTROLLER_STATE,
    DISPLACEMENT,
    REFERENCE,
    VOLTAGE_COMMAND,
    response_notes,
)
from dea_controller.analysis.paper import paper_errors
from dea_controller.laws.catalogue import CONTROLLER_LABELS, CONTROLLERS, controller_named

SINE_FREQUENCIES = (0.1, 0.5, 1.0, 4.0)  # Hz, Table 3
TRIANGLE_PERIODS = (12.0, 1.2)  # s, Fig. 10
WAVEFORMS = ("sine", "triangle", "step")
STEP_DURATION = 1.5  # s: a step run's default (the regimes' saturating step)


@dataclass(frozen=True)
class RunSpec:
    """One run of a sweep: a controller tracking one reference."""

    controller: str  # "open_loop", "pid" or "pbsmc" (laws.catalogue)
    waveform: str  # "sine", "triangle" or "step"
    period: float  # s, of the reference (a step's: the run's duration)
    duration: float  # s of samples (trajectory time in lockstep)
    repetition: int = 0  # 1..N in a sweep that repeats its runs, 0 in one that does not

    @property
    def frequency(self) -> float:
        """Hz of the reference."""
        return 1.0 / self.period

    @property
    def name(self) -> str:
        """The run's bag name: ``pbsmc_sine_0.5hz``, ``pid_step`` (``..._rep03``: a repetition)."""
        name = f"{self.controller}_{self.waveform}"
        name += "" if self.waveform == "step" else f"_{self.frequency:g}hz"
        return f"{name}_rep{self.repetition:02d}" if self.repetition else name

    def paper(self) -> tuple[float, float] | None:
        """The paper's (e_m, e_rms) for this run, if it reports them."""
        return paper_errors(self.controller, self.waveform, self.frequency)


def default_duration(period: float) -> float:
    """s: two periods below 0.5 Hz, three otherwise, and at least 2 s after the first period."""
    periods = 2 if period > 2.0 else 3
    return max(periods * period, math.ceil(2.0 / period + 1) * period)


def plan(
    controllers: Sequence[str] = CONTROLLERS,
    waveform: str = "sine",
    frequencies: Sequence[float] | None = None,
    duration: float | None = None,
    repetitions: int = 1,
) -> list[RunSpec]:
    """The runs of a sweep, by frequency then controller; raises ValueError for bad choices.

    With ``repetitions`` N > 1 the whole set is run N times over (so that a slow spell of the
    machine is spread over every run, not spent on one), each run named for its repetition.
    """
    if repetitions < 1:
        msg = f"repetitions must be at least 1, got {repetitions}"
        raise ValueError(msg)
    if not controllers:
        msg = f"controllers must be some of {', '.join(CONTROLLERS)}, got none"
        raise ValueError(msg)
    controllers = [controller_named(c) for c in controllers]
    if waveform not in WAVEFORMS:
        msg = f"waveform must be one of {', '.join(WAVEFORMS)}, got {waveform!r}"
        raise ValueError(msg)
    if waveform == "step":
        if frequencies is not None:
            msg = "a step has no frequency: leave out the frequencies"
            raise ValueError(msg)
        length = STEP_DURATION if duration is None else duration
        if not (math.isfinite(length) and length > 0.0):
            msg = f"duration must be positive, got {duration}"
            raise ValueError(msg)
        return _repeated([RunSpec(c, waveform, length, length) for c in controllers], repetitions)
    if frequencies is None:
        periods = [1.0 / f for f in SINE_FREQUENCIES] if waveform == "sine" else TRIANGLE_PERIODS
    else:
        if not frequencies or not all(math.isfinite(f) and f > 0.0 for f in frequencies):
            msg = f"frequencies must be positive, got {list(frequencies)}"
            raise ValueError(msg)
        periods = [1.0 / f for f in frequencies]
        names = [f"{1.0 / p:g}" for p in periods]
        if len(set(names)) != len(names):
            msg = f"frequencies must differ (each run has its own bag), got {list(frequencies)}"
            raise ValueError(msg)
    if duration is not None and not (math.isfinite(duration) and duration > 0.0):
        msg = f"duration must be positive, got {duration}"
        raise ValueError(msg)
    runs: list[RunSpec] = []
    for period in periods:
        length = duration if duration is not None else default_duration(period)
        if length < 2 * period:
            msg = (
                f"a {length:g} s run at {1 / period:g} Hz has no whole period after the first "
                f"(needs at least {2 * period:g} s)"
            )
            raise ValueError(msg)
        runs.extend(RunSpec(c, waveform, period, length) for c in controllers)
    return _repeated(runs, repetitions)


def _repeated(runs: list[RunSpec], repetitions: int) -> list[RunSpec]:
    """``runs`` once (``repetitions`` 1), or the whole set N times, each named for its turn."""
    if repetitions == 1:
        return runs
    return [
        RunSpec(r.controller, r.waveform, r.period, r.duration, repetition)
        for repetition in range(1, repetitions + 1)
        for r in runs
    ]


@dataclass
class RunResult:
    """What one run gave: errors from its bag, or the reason it has none."""

    spec: RunSpec
    bag: str
    e_m: float | None = None  # %
    e_rms: float | None = None  # %
    samples: int = 0
    error: str | None = None  # why the run failed, naming the node
    wall_time: float = 0.0  # s
    published: dict[str, int] | None = None  # topic -> messages the nodes published
    written: dict[str, int] | None = None  # topic -> messages in the bag
    ringing: float | None = None  # %: the ringing score of the voltage commands
    rings: bool | None = None  # the score above the ringing threshold
    overshoot: float | None = None  # % of a step (bag_metrics.BagMetrics)
    settling_time: float | None = None  # s after a step into its 2 % band
    peak_after: float | None = None  # % after an e-stop or a push
    recovery_time: float | None = None  # s after it into the 2 % band
    # %: the run's tracking_monitor at its end (sweep --monitor), from its messages in the bag
    live_e_m: float | None = None
    live_e_rms: float | None = None
    # share of the loop's samples answered within one sample period, by the plant's (or the
    # hardware driver's) own count in its stats file; None in lockstep, or without the file
    on_time: float | None = None

    def as_dict(self) -> dict[str, Any]:
        """JSON-ready fields, with the paper's figures for the run."""
        paper = self.spec.paper()
        return {
            "controller": self.spec.controller,
            "waveform": self.spec.waveform,
            "frequency": self.spec.frequency,
            "period": self.spec.period,
            "duration": self.spec.duration,
            "repetition": self.spec.repetition,
            "bag": self.bag,
            "e_m": self.e_m,
            "e_rms": self.e_rms,
            "samples": self.samples,
            "paper_e_m": paper[0] if paper else None,
            "paper_e_rms": paper[1] if paper else None,
            "error": self.error,
            "wall_time": self.wall_time,
            "published": self.published,
            "written": self.written,
            "ringing": self.ringing,
            "rings": self.rings,
            "overshoot": self.overshoot,
            "settling_time": self.settling_time,
            "peak_after": self.peak_after,
            "recovery_time": self.recovery_time,
            "live_e_m": self.live_e_m,
            "live_e_rms": self.live_e_rms,
            "on_time": self.on_time,
        }


COUNTED_TOPICS = (DISPLACEMENT, VOLTAGE_COMMAND, CONTROLLER_STATE, REFERENCE)


def _recording_gaps(result: RunResult) -> list[str]:
    """What the bag lacks (or has more of) against what the nodes published, per topic."""
    published, written = result.published or {}, result.written or {}
    unknown = [t for t in COUNTED_TOPICS if t not in published]
    differ = {t: n - written.get(t, 0) for t, n in published.items() if written.get(t, 0) != n}
    notes = [f"{t} {n} missing" if n > 0 else f"{t} {-n} more" for t, n in differ.items()]
    return notes + [f"{t} published count unknown" for t in unknown]


def complete(result: RunResult) -> bool:
    """Whether the run's bag holds every message its nodes say they published.

    Every loop topic is compared: one whose published count is unknown (its node's report
    missing) is never counted as complete.
    """
    return not _recording_gaps(result)


def recorded(result: RunResult) -> str:
    """Whether the bag holds every message the nodes published, or what differs, per topic.

    See :func:`complete`.
    """
    notes = _recording_gaps(result)
    if not notes:
        return f"the bag holds all {sum((result.published or {}).values())} messages published"
    return "the bag differs from what was published: " + ", ".join(notes)


def _cell(result: RunResult | None) -> str:
    if result is None:
        return "—"
    if result.e_m is None or result.e_rms is None:
        return "failed"
    return "; ".join([f"{result.e_m:.2f} / {result.e_rms:.2f}", *response_notes(result)])


def summary_markdown(results: Iterable[RunResult], title: str) -> str:
    """Our e_m / e_rms beside the paper's, one row per controller and one column per frequency."""
    results = list(results)
    frequencies = sorted({r.spec.frequency for r in results})
    by_key = {(r.spec.controller, r.spec.frequency): r for r in results}
    controllers = [c for c in CONTROLLERS if any(r.spec.controller == c for r in results)]
    steps = {r.spec.frequency for r in results if r.spec.waveform == "step"}
    columns = ["step" if f in steps else f"{f:g} Hz" for f in frequencies]
    header = "| Controller | " + " | ".join(columns) + " |"
    lines = [
        f"# {title}",
        "",
        "e_m / e_rms in % of the reference's range (eq. 17), over the whole periods after the "
        "first; ours, then the paper's (Table 3; Fig. 10 for triangles) where it gives them. "
        "A step's: in % of the step, from its 2 % settling on; an e-stop's or a push's peak "
        "and recovery: after its end.",
        "",
        header,
        "|" + "---|" * (len(frequencies) + 1),
    ]
    for controller in controllers:
        ours = [_cell(by_key.get((controller, f))) for f in frequencies]
        lines.append(f"| {CONTROLLER_LABELS[controller]} (ours) | " + " | ".join(ours) + " |")
        paper = []
        for f in frequencies:
            result = by_key.get((controller, f))
            figures = result.spec.paper() if result else None
            paper.append(f"{figures[0]:.2f} / {figures[1]:.2f}" if figures else "—")
        if any(p != "—" for p in paper):
            lines.append(f"| {CONTROLLER_LABELS[controller]} (paper) | " + " | ".join(paper) + " |")
    incomplete = [r for r in results if not r.error and not complete(r)]
    if incomplete:
        lines += ["", "Bags that differ from what was published:", ""]
        lines += [f"- {r.spec.name}: {recorded(r)}" for r in incomplete]
    failures = [r for r in results if r.error]
    if failures:
        lines += ["", "Failed runs:", ""]
        lines += [f"- {r.spec.name}: {r.error}" for r in failures]
    return "\n".join(lines) + "\n"


def summary_json(results: Iterable[RunResult], info: Mapping[str, Any]) -> dict[str, Any]:
    """The sweep's results and what describes it, JSON-ready."""
    return {**info, "runs": [r.as_dict() for r in results]}


def pbsmc_verdict(results: Sequence[RunResult]) -> str | None:
    """Whether PBSMC is at or below the paper's PBSMC row at every sine frequency run."""
    rows = [r for r in results if r.spec.controller == "pbsmc" and r.spec.waveform == "sine"]
    papers = [(r, paper) for r in rows if (paper := r.spec.paper()) is not None]
    if not papers:
        return None
    ok = all(
        r.e_m is not None and r.e_rms is not None and r.e_m <= e_m and r.e_rms <= e_rms
        for r, (e_m, e_rms) in papers
    )
    verdict = "at or below" if ok else "NOT at or below"
    return f"PBSMC is {verdict} the paper's PBSMC row at every frequency run."


WORST_TO_LOCKSTEP_GOAL = 1.5  # issue 13: the worst wall-clock run within 1.5x lockstep's errors
# a wall-clock run kept time if its loop answered this share of its samples within one period
# (issue 13's target on the default scheduler)
KEPT_TIME = 0.99


def kept_time(result: RunResult) -> bool:
    """Whether a wall-clock run's loop answered ``KEPT_TIME`` of its samples within a period."""
    return result.on_time is not None and result.on_time >= KEPT_TIME


def _worst_ratio(
    e_m: float | None, e_rms: float | None, lockstep_e_m: float | None, lockstep_e_rms: float | None
) -> float | None:
    """The larger of e_m's and e_rms's ratios to lockstep's (None without all four, or at 0)."""
    if e_m is None or e_rms is None or lockstep_e_m is None or lockstep_e_rms is None:
        return None
    if lockstep_e_m <= 0.0 or lockstep_e_rms <= 0.0:
        return None
    return max(e_m / lockstep_e_m, e_rms / lockstep_e_rms)


@dataclass(frozen=True)
class RepetitionRow:
    """One controller at one frequency over a sweep's repetitions, against its lockstep run."""

    controller: str
    frequency: float  # Hz
    runs: int  # repetitions with figures
    failed: int  # repetitions without (the reasons are in their results)
    incomplete: int  # repetitions with figures whose bag lacks messages that were published
    median_e_m: float | None  # %
    median_e_rms: float | None
    worst_e_m: float | None
    worst_e_rms: float | None
    lockstep_e_m: float | None  # %, None without a lockstep run
    lockstep_e_rms: float | None
    rang: int  # repetitions whose commands rang
    worst_ringing: float | None  # %: the largest ringing score of the repetitions
    lockstep_ringing: float | None
    worst_on_time: float | None  # the lowest on-time share of the repetitions with figures
    kept: int  # repetitions with figures that kept time (kept_time)
    kept_worst_e_m: float | None  # %: the worst of those
    kept_worst_e_rms: float | None

    @property
    def worst_ratio(self) -> float | None:
        """The worst repetition's e_m and e_rms over lockstep's, whichever is larger."""
        return _worst_ratio(
            self.worst_e_m, self.worst_e_rms, self.lockstep_e_m, self.lockstep_e_rms
        )

    @property
    def kept_worst_ratio(self) -> float | None:
        """As :attr:`worst_ratio`, over the repetitions that kept time only."""
        return _worst_ratio(
            self.kept_worst_e_m, self.kept_worst_e_rms, self.lockstep_e_m, self.lockstep_e_rms
        )

    def as_dict(self) -> dict[str, Any]:
        """JSON-ready fields, with the ratios."""
        return {
            **asdict(self),
            "worst_ratio": self.worst_ratio,
            "kept_worst_ratio": self.kept_worst_ratio,
        }


def repetition_rows(
    results: Sequence[RunResult], lockstep: Sequence[RunResult] = ()
) -> list[RepetitionRow]:
    """Median and worst e_m / e_rms per controller and frequency, against the lockstep runs."""
    baseline = {(r.spec.controller, r.spec.frequency): r for r in lockstep if r.error is None}
    keys = sorted(
        {(r.spec.controller, r.spec.frequency) for r in results},
        key=lambda k: (k[1], CONTROLLERS.index(k[0])),
    )
    rows = []
    for key in keys:
        runs = [r for r in results if (r.spec.controller, r.spec.frequency) == key]
        done = [r for r in runs if r.error is None and r.e_m is not None and r.e_rms is not None]
        e_m = [r.e_m for r in done if r.e_m is not None]
        e_rms = [r.e_rms for r in done if r.e_rms is not None]
        scores = [r.ringing for r in done if r.ringing is not None]
        shares = [r.on_time for r in done if r.on_time is not None]
        kept = [r for r in done if kept_time(r)]
        base = baseline.get(key)
        rows.append(
            RepetitionRow(
                controller=key[0],
                frequency=key[1],
                runs=len(done),
                failed=len(runs) - len(done),
                incomplete=sum(1 for r in done if not complete(r)),
                median_e_m=statistics.median(e_m) if e_m else None,
                median_e_rms=statistics.median(e_rms) if e_rms else None,
                worst_e_m=max(e_m, default=None),
                worst_e_rms=max(e_rms, default=None),
                lockstep_e_m=base.e_m if base else None,
                lockstep_e_rms=base.e_rms if base else None,
                rang=sum(1 for r in done if r.rings),
                worst_ringing=max(scores, default=None),
                lockstep_ringing=base.ringing if base else None,
                worst_on_time=min(shares, default=None),
                kept=len(kept),
                kept_worst_e_m=max((r.e_m for r in kept if r.e_m is not None), default=None),
                kept_worst_e_rms=max((r.e_rms for r in kept if r.e_rms is not None), default=None),
            )
        )
    return rows


def _pair(e_m: float | None, e_rms: float | None) -> str:
    return "—" if e_m is None or e_rms is None else f"{e_m:.2f} / {e_rms:.2f}"


def _goal_verdict(ratios: Sequence[tuple[RepetitionRow, float | None]], met: str) -> str:
    """'1.5x lockstep: NOT met at ...' naming the rows over the goal, or ``met``."""
    over = [
        f"{r.controller} {r.frequency:g} Hz (x{q:.2f})"
        for r, q in ratios
        if q is not None and q > WORST_TO_LOCKSTEP_GOAL
    ]
    return (
        f"{WORST_TO_LOCKSTEP_GOAL:g}x lockstep: "
        + ("NOT met at " + ", ".join(over) if over else met)
        + "."
    )


def repetition_markdown(rows: Sequence[RepetitionRow], title: str) -> str:
    """The repetitions' table and the verdicts on the worst-run and ringing goals."""
    lines = [
        f"# {title}",
        "",
        "e_m / e_rms in % (eq. 17) over each controller's repetitions at each frequency; the "
        "lockstep column is the same run in lockstep; worst / lockstep is the larger of the two "
        f"ratios (goal <= {WORST_TO_LOCKSTEP_GOAL:g}); rang counts the repetitions whose "
        "commands rang (ringing score in % of the voltage's span); an incomplete run's bag lacks "
        "messages that were published, and its figures are those of what the bag holds. On "
        "time is the share of a run's samples its loop answered within one period (the plant's "
        f"or the driver's count), the lowest of the repetitions; a run kept time at "
        f">= {KEPT_TIME:.0%}, and the last column is the worst of those against lockstep.",
        "",
        "| Controller | f (Hz) | runs | median | worst | lockstep | worst / lockstep | rang | "
        "worst ringing (lockstep) | on time (lowest) | kept time | kept: worst / lockstep |",
        "|---|---|---|---|---|---|---|---|---|---|---|---|",
    ]
    for row in rows:
        ratio = row.worst_ratio
        ringing = "—" if row.worst_ringing is None else f"{row.worst_ringing:.2f}"
        if row.lockstep_ringing is not None:
            ringing += f" ({row.lockstep_ringing:.2f})"
        notes = [f"{row.incomplete} incomplete"] if row.incomplete else []
        notes += [f"+{row.failed} failed"] if row.failed else []
        runs = f"{row.runs}" + (f" ({', '.join(notes)})" if notes else "")
        on_time = "—" if row.worst_on_time is None else f"{row.worst_on_time:.1%}"
        kept_ratio = row.kept_worst_ratio
        lines.append(
            f"| {CONTROLLER_LABELS[row.controller]} | {row.frequency:g} | {runs} | "
            f"{_pair(row.median_e_m, row.median_e_rms)} | {_pair(row.worst_e_m, row.worst_e_rms)} "
            f"| {_pair(row.lockstep_e_m, row.lockstep_e_rms)} | "
            f"{'—' if ratio is None else f'{ratio:.2f}'} | {row.rang} of {row.runs} | {ringing} "
            f"| {on_time} | {row.kept} of {row.runs} | "
            f"{'—' if kept_ratio is None else f'{kept_ratio:.2f}'} |"
        )
    closed = [r for r in rows if r.controller != "open_loop"]
    rang = sum(r.rang for r in closed)
    total = sum(r.runs for r in closed)
    kept = sum(r.kept for r in closed)
    lines += [
        "",
        "Worst run within "
        + _goal_verdict([(row, row.worst_ratio) for row in rows], "met wherever measured"),
        f"Of the runs that kept time ({kept} of {total} closed-loop runs), the worst within "
        + _goal_verdict(
            [(row, row.kept_worst_ratio) for row in rows],
            "met wherever one kept time" if kept else "no run kept time",
        ),
        f"Closed-loop runs that rang: {rang} of {total}.",
    ]
    return "\n".join(lines) + "\n"
