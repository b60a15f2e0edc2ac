"""The gain search's cost: a law's error as a share of the open loop's, in its worst case.

A case's e_m and e_rms (eq. 17, over whole periods after the first) each divided by the open
loop's on the same reference and plant in lockstep; a case's draws make its score by
:func:`draw_statistic`, and the cost is the worst case's score. The candidates of a search's
generation are simulated together (:func:`candidate_scores`: one batched loop per duration).
"""

from __future__ import annotations

import math
from collections.abc import Mapping, Sequence
from functools import cache

import numpy as np

from dea_controller.analysis.metrics import TrackingErrors, tracking_errors, whole_periods
from dea_controller.experiments.tuning_cases import SAMPLE_RATE, VOLTAGE_MAP, Case
from dea_controller.laws.catalogue import OPEN_LOOP
from dea_controller.loop.batch_loop import simulate_batch
from dea_controller.loop.closed_loop import simulate
from dea_controller.loop.latency_profile import FloatArray, LatencyProfile
from dea_controller.loop.law_builders import build_batch_controller, build_controller
from dea_plant_sim.plant import DeaPlant

FAILED = 1e3  # the cost of a loop that left the model's domain
# how a case's draws make its score (draw_statistic); the cost is the worst case's score
DRAW_STATISTICS = ("worst", "mean")


def case_errors(
    kind: str,
    gains: Mapping[str, float],
    case: Case,
    seed: int = 0,
    reference_lead: float = 0.0,
) -> TrackingErrors:
    """e_m, e_rms of ``kind`` with ``gains`` on ``case`` (latency draws seeded by ``seed``)."""
    record = simulate(
        build_controller(kind, gains, VOLTAGE_MAP),
        case.trajectory,
        (case.periods + 1) * case.period,
        sample_rate=SAMPLE_RATE,
        plant=DeaPlant(case.plant),
        voltage_map=VOLTAGE_MAP,
        latency=None if case.profile is None else case.profile.sampler(seed),
        reference_lead=reference_lead,
    )
    window = whole_periods(record.time, case.period, skip=1)
    return tracking_errors(record.measurement[window], record.reference[window])


_OPEN_LOOP_ERRORS: dict[str, TrackingErrors] = {}  # by reference, window and plant


def open_loop_errors(case: Case) -> TrackingErrors:
    """The open loop's e_m, e_rms on the case's reference and plant, in lockstep."""
    key = repr((case.trajectory, case.period, case.periods, case.plant))
    if key not in _OPEN_LOOP_ERRORS:
        lockstep = Case("open loop", case.trajectory, case.period, case.periods, case.plant)
        _OPEN_LOOP_ERRORS[key] = case_errors(OPEN_LOOP, {}, lockstep)
    return _OPEN_LOOP_ERRORS[key]


def batch_case_errors(
    kind: str, gain_sets: Sequence[Mapping[str, float]], runs: Sequence[tuple[Case, int]]
) -> list[list[TrackingErrors | None]]:
    """:func:`case_errors` of each gain set on each (case, seed) of ``runs``, None where it failed.

    Every run of every gain set is one loop of a single batched simulation (the runs must be
    of one duration), equal to the one-at-a-time loop to rounding
    (:func:`~dea_controller.loop.batch_loop.simulate_batch`), under the same latency draws.
    """
    durations = {(case.periods + 1) * case.period for case, _ in runs}
    if len(durations) != 1:
        msg = f"one batch runs cases of one duration, got {sorted(durations)} s"
        raise ValueError(msg)
    (duration,) = durations
    samples = round(duration * SAMPLE_RATE) + 1
    loops = [(case, seed, gains) for case, seed in runs for gains in gain_sets]
    record = simulate_batch(
        build_batch_controller(kind, [gains for _, _, gains in loops], VOLTAGE_MAP),
        [case.trajectory for case, _, _ in loops],
        duration,
        [case.plant for case, _, _ in loops],
        sample_rate=SAMPLE_RATE,
        voltage_map=VOLTAGE_MAP,
        latency=np.stack(
            [
                np.zeros(samples) if case.profile is None else _draws(case.profile, seed, samples)
                for case, seed, _ in loops
            ]
        ),
    )
    errors: list[TrackingErrors | None] = []
    for b, (case, _, _) in enumerate(loops):
        if record.failed[b]:
            errors.append(None)
            continue
        window = whole_periods(record.time, case.period, skip=1)
        errors.append(tracking_errors(record.measurement[b, window], record.reference[b, window]))
    width = len(gain_sets)
    return [errors[r * width : (r + 1) * width] for r in range(len(runs))]


@cache
def _draws(profile: LatencyProfile, seed: int, samples: int) -> FloatArray:
    """A profile's draws for a case (the same for every candidate: drawn once)."""
    draws = profile.draws(seed, samples)
    draws.flags.writeable = False
    return draws


def open_loop_share(errors: TrackingErrors | None, reference: TrackingErrors) -> float:
    """The larger of e_m and e_rms as shares of the open loop's; ``FAILED`` for a failed loop."""
    if errors is None:
        return FAILED
    score = max(
        errors.max_error_percent / reference.max_error_percent,
        errors.rms_error_percent / reference.rms_error_percent,
    )
    return score if math.isfinite(score) else FAILED


def draw_scores(
    kind: str, gains: Mapping[str, float], case: Case, reference_lead: float = 0.0
) -> list[tuple[TrackingErrors, float]]:
    """Per draw of the case: e_m, e_rms and the larger of the two as shares of the open loop's.

    One loop at a time (the lead is the answerer's). Raises RuntimeError or ValueError when the
    loop fails (unstable, or gains the law refuses).
    """
    reference = open_loop_errors(case)
    draws = []
    for seed in case.seeds:
        e = case_errors(kind, gains, case, seed, reference_lead)
        draws.append((e, open_loop_share(e, reference)))
    return draws


def case_score(
    kind: str, gains: Mapping[str, float], case: Case, reference_lead: float = 0.0
) -> float:
    """The larger of e_m and e_rms as shares of the open loop's, on the case's worst draw.

    ``FAILED`` if the loop fails.
    """
    try:
        return max(score for _, score in draw_scores(kind, gains, case, reference_lead))
    except (RuntimeError, ValueError):  # unstable, or gains the law refuses
        return FAILED


def draw_statistic(shares: Sequence[float], statistic: str = "worst") -> float:
    """A case's score from its draws' shares: their worst, or their mean; ``FAILED`` if any is.

    ``worst`` is what the defaults were tuned on; ``mean`` scores a wall-clock condition by what
    its draws give on average (a case's worst draw is set by the profile's longest burst of
    missed samples, which moves with the draw and with the gains' last digits: docs/tuning.md).
    """
    if statistic not in DRAW_STATISTICS:
        msg = f"statistic must be one of {', '.join(DRAW_STATISTICS)}, got {statistic!r}"
        raise ValueError(msg)
    if not shares:
        msg = "a case needs at least one draw"
        raise ValueError(msg)
    if any(share >= FAILED for share in shares):
        return FAILED
    return max(shares) if statistic == "worst" else math.fsum(shares) / len(shares)


def cost(
    kind: str, gains: Mapping[str, float], cases: Sequence[Case], statistic: str = "worst"
) -> float:
    """The worst case score over ``cases`` (each :func:`draw_statistic` of its draws).

    ``FAILED`` if any case fails.
    """
    (only,) = candidate_costs([gains], kind, cases, statistic)
    return only


def gains_accepted(kind: str, gains: Mapping[str, float]) -> bool:
    """Whether the law of ``kind`` builds a controller with ``gains`` (it refuses some)."""
    try:
        build_controller(kind, gains, VOLTAGE_MAP)
    except ValueError:  # gains the law refuses
        return False
    return True


def candidate_costs(
    candidates: Sequence[Mapping[str, float]],
    kind: str,
    cases: Sequence[Case],
    statistic: str = "worst",
) -> list[float]:
    """:func:`cost` of each candidate, in order (a search's batch).

    The cases of one duration, with all their draws, are one batched simulation of every
    candidate still standing (one that failed an earlier batch costs ``FAILED`` and is not
    simulated further); a candidate's cost is its own, whatever else is in the batch.
    """
    return candidate_scores(candidates, kind, cases, (statistic,))[statistic]


def candidate_scores(
    candidates: Sequence[Mapping[str, float]],
    kind: str,
    cases: Sequence[Case],
    statistics: Sequence[str] = DRAW_STATISTICS,
) -> dict[str, list[float]]:
    """:func:`candidate_costs` under each of ``statistics``, from one simulation of each run.

    A candidate fails under every statistic or under none (:func:`draw_statistic`), so which
    candidates are still standing does not depend on the statistic.
    """
    if not statistics:
        msg = f"at least one statistic is needed (of {', '.join(DRAW_STATISTICS)})"
        raise ValueError(msg)
    for statistic in statistics:  # refuses an unknown statistic before any simulation
        draw_statistic([0.0], statistic)
    built = [i for i, gains in enumerate(candidates) if gains_accepted(kind, gains)]
    worst = {statistic: dict.fromkeys(built, 0.0) for statistic in statistics}
    standing_of = worst[statistics[0]]  # the same candidates fail under every statistic
    by_duration: dict[float, list[Case]] = {}
    for case in cases:
        by_duration.setdefault((case.periods + 1) * case.period, []).append(case)
    for group in by_duration.values():
        standing = [i for i, w in standing_of.items() if w < FAILED]
        if not standing:
            break
        runs = [(case, seed) for case in group for seed in case.seeds]
        errors = batch_case_errors(kind, [candidates[i] for i in standing], runs)
        owners = [k for k, case in enumerate(group) for _ in case.seeds]  # each run's case
        shares: dict[tuple[int, int], list[float]] = {}
        for k, (case, _), run_errors in zip(owners, runs, errors, strict=True):
            reference = open_loop_errors(case)
            for i, e in zip(standing, run_errors, strict=True):
                shares.setdefault((i, k), []).append(open_loop_share(e, reference))
        for statistic, costs in worst.items():
            for (i, _), case_shares in shares.items():
                costs[i] = max(costs[i], draw_statistic(case_shares, statistic))
    return {
        statistic: [min(costs.get(i, FAILED), FAILED) for i in range(len(candidates))]
        for statistic, costs in worst.items()
    }
