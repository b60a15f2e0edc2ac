"""``ros2 run dea_controller tune_gains pbsmc|pid``: one robust tuning procedure for both laws.

A ROS-free global search (the module's functions) and its command line, which writes the gains
as a parameter file for the controller node and prints how they score.

Both laws get the same optimiser (scipy's differential evolution over the gains' logarithms,
fixed seed, within ``BOUNDS``), the same budget and the same cost, on the same *training*
cases: the reference generator's default sine at 0.5, 1 and 4 Hz on Table 1's plant and at 1 and
4 Hz on a weaker plant whose reference peak needs 97 % of the amplifier's voltage
(``dea_plant_sim/config/weak_plant.yaml``; the laser with the datasheet's noise), each run in
lockstep and replaying the two wall-clock latency profiles measured on this project's loops
(:mod:`dea_controller.loop.latency_profile`: ``plant_sim`` in realtime, and the emulated rig),
misses included, each profile in three draws
(``LATENCY_SEEDS``). The cost is the worst, over the cases and draws, of e_m and e_rms (eq. 17,
over whole periods after the first) each divided by the open loop's on the same reference and
plant in lockstep: the share of the open-loop error the law leaves in its worst case. Nothing of
the paper's figures enters it.

The gains are then scored on *held-out* cases the search never saw (:func:`held_out_cases`:
other frequencies, a triangle, the perturbed plant of ``dea_plant_sim/config``), under the same
three conditions. PBSMC's force bound F is searched from 1 % of the force the amplifier can
deliver up to that force, so the search may let it bind.
"""

from __future__ import annotations

import argparse
import dataclasses
import math
import sys
from collections.abc import Callable, Mapping, Sequence
from dataclasses import dataclass
from functools import cache
from pathlib import Path

import numpy as np
from ament_index_python.packages import get_package_share_directory

from dea_controller.analysis.identify_cli import plant_params_file
from dea_controller.analysis.metrics import TrackingErrors, tracking_errors, whole_periods
from dea_controller.laws.catalogue import CONTROLLER_EXECUTABLES, OPEN_LOOP
from dea_controller.loop.batch_loop import simulate_batch
from dea_controller.loop.closed_loop import simulate
from dea_controller.loop.latency_profile import FloatArray, LatencyProfile
from dea_controller.loop.law_builders import BUILDERS, build_batch_controller, build_controller
from dea_controller.loop.reference import SineTrajectory, Trajectory, TriangleTrajectory
from dea_controller.loop.voltage_map import VoltageMap
from dea_controller.recording.parameter_files import parameters_file, read_parameters_file
from dea_interfaces.blas_threads import limit_blas_threads
from dea_plant_sim.log_search import log_space_search
from dea_plant_sim.model import DeaModelParams
from dea_plant_sim.parallel import ChunkedMap, add_cluster_arguments
from dea_plant_sim.plant import DeaPlant

AMPLITUDE, OFFSET = 1.0e-4, 1.5e-4  # m: the reference generator's defaults
VOLTAGE_MAP = VoltageMap()
SAMPLE_RATE = 1000.0  # Hz: every case's, as the nodes' default
FAILED = 1e3  # the cost of a loop that left the model's domain
PROFILES = Path(__file__).parent / "latency_profiles"
WALL_CLOCK_PROFILES = ("plant_sim_realtime", "emulated_rig")
# Three draws of each profile's latencies and misses. Scored on one, the search fitted that
# draw: PBSMC's best training cost was 0.142 at the gains it found and 0.193 at the same gains
# rounded to three significant figures (e_m, a maximum, follows the draws' worst moment).
LATENCY_SEEDS = (0, 1, 2)
# Draws the search never saw: the worst of e_m over a few draws is what the search minimises, so
# its figure flatters the gains it found (0.140 for PID's, 0.19-0.20 for the same gains rounded
# to three or four figures); these tell what the gains hold on new draws.
FRESH_SEEDS = tuple(range(10, 20))
# how a case's draws make its score (draw_statistic); the cost is the worst case's score
DRAW_STATISTICS = ("worst", "mean")

# log10 bounds of the searched gains (SI units)
BOUNDS: dict[str, dict[str, tuple[float, float]]] = {
    "pbsmc": {
        "lambda_": (-4.0, -1.0),
        "force_bound": (
            math.log10(0.01 * VOLTAGE_MAP.max_force),
            math.log10(VOLTAGE_MAP.max_force),
        ),
        "kp": (0.0, 3.5),
        "ki": (2.0, 6.5),
        "kd": (-4.0, 0.0),
    },
    "pid": {"kp": (0.0, 3.5), "ki": (2.0, 6.5), "kd": (-4.0, 0.0)},
}


@dataclass(frozen=True)
class Case:
    """One scored run: a periodic reference on a plant, in lockstep or with a latency profile."""

    name: str
    trajectory: Trajectory
    period: float  # s: the errors are taken over whole periods after the first
    periods: int  # measured
    plant: DeaModelParams
    profile: LatencyProfile | None = None  # None: lockstep
    # the latency draws' seeds: a case under a profile is scored on its worst draw
    seeds: tuple[int, ...] = (0,)

    @property
    def condition(self) -> str:
        """``lockstep`` or the profile's name."""
        return "lockstep" if self.profile is None else self.profile.name


@cache
def latency_profile(name: str) -> LatencyProfile:
    """A profile shipped in ``latency_profiles/`` (measured; each says where and when)."""
    return LatencyProfile.load(PROFILES / f"{name}.json")


def _shipped_plant(name: str) -> DeaModelParams:
    share = Path(get_package_share_directory("dea_plant_sim"))
    return plant_params_file(share / "config" / f"{name}.yaml")


@cache
def perturbed_plant() -> DeaModelParams:
    """The plant of ``dea_plant_sim/config/perturbed_plant.yaml``: Table 1 moved by 2-33 %."""
    return _shipped_plant("perturbed_plant")


@cache
def weak_plant() -> DeaModelParams:
    """The plant of ``dea_plant_sim/config/weak_plant.yaml``, for training.

    Eleven parameters moved by 8-15 %, the actuation down, so the reference's peak needs 97 %
    of the amplifier's voltage (Table 1: 86 %). Training on Table 1 alone, the search lowered
    PBSMC's force bound below the amplifier's force, which costs nothing there and binds on
    any plant that needs the full stroke (held out: the perturbed plant, e_m 7.2 -> 17.0 %).
    """
    return _shipped_plant("weak_plant")


def _under_every_condition(
    name: str, trajectory: Trajectory, period: float, periods: int, plant: DeaModelParams
) -> list[Case]:
    profiles = (None, *(latency_profile(p) for p in WALL_CLOCK_PROFILES))
    return [
        Case(
            f"{name}, {'lockstep' if p is None else p.name}",
            trajectory,
            period,
            periods,
            plant,
            p,
            (0,) if p is None else LATENCY_SEEDS,
        )
        for p in profiles
    ]


def _sine(frequency: float, plant: DeaModelParams, label: str = "") -> list[Case]:
    periods = max(1, math.ceil(0.5 * frequency))  # at least half a second measured
    return _under_every_condition(
        f"sine {frequency:g} Hz{label}",
        SineTrajectory(AMPLITUDE, OFFSET, frequency),
        1.0 / frequency,
        periods,
        plant,
    )


def training_cases() -> list[Case]:
    """Sines at 0.5, 1 and 4 Hz on Table 1 and at 1 and 4 Hz on :func:`weak_plant`.

    Each in lockstep and under both latency profiles.
    """
    table_1 = DeaModelParams()
    return [
        *(c for f in (0.5, 1.0, 4.0) for c in _sine(f, table_1)),
        *(c for f in (1.0, 4.0) for c in _sine(f, weak_plant(), ", weak plant")),
    ]


def held_out_cases() -> list[Case]:
    """What the search never sees, each in lockstep and under both latency profiles.

    Sines at 0.2 and 2 Hz, a 1.2 s triangle, and the perturbed plant at 1 and 4 Hz.
    """
    table_1 = DeaModelParams()
    return [
        *_sine(0.2, table_1),
        *_sine(2.0, table_1),
        *_under_every_condition(
            "triangle 1.2 s", TriangleTrajectory(AMPLITUDE, OFFSET, 1.2), 1.2, 1, table_1
        ),
        *_sine(1.0, perturbed_plant(), ", perturbed plant"),
        *_sine(4.0, perturbed_plant(), ", perturbed plant"),
    ]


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


def with_seeds(cases: Sequence[Case], seeds: tuple[int, ...]) -> list[Case]:
    """The cases with other latency draws (lockstep ones unchanged: they have one run)."""
    return [c if c.profile is None else dataclasses.replace(c, seeds=seeds) for c in cases]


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


def _builds(kind: str, gains: Mapping[str, float]) -> bool:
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
    built = [i for i, gains in enumerate(candidates) if _builds(kind, gains)]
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


@dataclass(frozen=True)
class Tuning:
    """What the search found."""

    kind: str
    gains: dict[str, float]
    cost: float
    start_cost: float | None  # of the given starting gains
    evaluations: int
    seconds: float
    # scipy's criterion held (the population's costs within tol of their mean), not the budget
    # or maxiter that ended the search
    converged: bool = False


def tune(
    kind: str,
    cases: Sequence[Case] | None = None,
    *,
    start: Mapping[str, float] | None = None,
    seed: int = 0,
    popsize: int = 6,
    maxiter: int = 12,
    budget: float = 3600.0,
    progress: Callable[[float, float, dict[str, float]], None] | None = None,
    workers: int = 1,
    scheduler: str | None = None,
    statistic: str = "worst",
) -> Tuning:
    """Search the gains of ``kind`` (``pbsmc`` or ``pid``) minimising :func:`cost`.

    On ``cases``, :func:`training_cases` by default, each case scored by ``statistic`` over its
    draws (:func:`draw_statistic`). Each generation's candidates are scored
    as one batch, split over ``workers`` local processes or the workers of the Dask cluster at
    ``scheduler`` (:class:`~dea_plant_sim.parallel.ChunkedMap`): the same gains for a seed
    wherever they run.
    """
    if kind not in BOUNDS:
        msg = f"kind must be one of {', '.join(BOUNDS)}, got {kind!r}"
        raise ValueError(msg)
    training = training_cases() if cases is None else list(cases)
    if not training:
        msg = "no cases to tune on"
        raise ValueError(msg)
    draw_statistic([0.0], statistic)  # refuses an unknown statistic before the search
    start_cost = None if start is None else cost(kind, dict(start), training, statistic)
    with ChunkedMap(
        candidate_costs, (kind, training, statistic), workers=workers, scheduler=scheduler
    ) as scores:
        found = log_space_search(
            None,
            BOUNDS[kind],
            batch_cost=scores,
            start=start,
            seed=seed,
            popsize=popsize,
            maxiter=maxiter,
            budget=budget,
            progress=None
            if progress is None
            else lambda _g, best, gains, t: progress(t, best, gains),
        )
    return Tuning(
        kind=kind,
        gains=found.values,
        cost=found.cost,
        start_cost=start_cost,
        evaluations=found.evaluations,
        seconds=found.seconds,
        converged=found.converged,
    )


def default_gains(kind: str) -> dict[str, float]:
    """The node's default gains of ``kind`` (its parameters' defaults)."""
    defaults = {spec.name: spec.default for spec in BUILDERS[kind].parameters}
    return {n: float(defaults[n]) for n in BOUNDS[kind]}


def score_table(
    kind: str,
    gain_sets: Mapping[str, Mapping[str, float]],
    cases: Sequence[Case],
    statistic: str = "worst",
) -> str:
    """Markdown: per case and gain set, e_m / e_rms and the score.

    e_m / e_rms in % (the first draw's); the score is the share of the open loop's error (the
    ``statistic`` of the draws': :func:`draw_statistic`).
    """
    names = list(gain_sets)
    lines = [
        "| case | open loop | " + " | ".join(f"{n}: e_m / e_rms (score)" for n in names) + " |",
        "|---|---|" + "---|" * len(names),
    ]
    worst = dict.fromkeys(names, 0.0)
    built = [name for name in names if _builds(kind, gain_sets[name])]
    for case in cases:
        reference = open_loop_errors(case)
        runs = [(case, seed) for seed in case.seeds]
        draws = batch_case_errors(kind, [gain_sets[n] for n in built], runs) if built else []
        cells = []
        for name in names:
            if name not in built:
                cells.append("refused")
                worst[name] = FAILED
                continue
            errors = [run[built.index(name)] for run in draws]
            first = errors[0]
            if first is None or any(e is None for e in errors):
                cells.append("fails")
                worst[name] = FAILED
                continue
            score = draw_statistic([open_loop_share(e, reference) for e in errors], statistic)
            worst[name] = max(worst[name], score)
            cells.append(
                f"{first.max_error_percent:.2f} / {first.rms_error_percent:.2f} ({score:.3f})"
            )
        lines.append(
            f"| {case.name} | {reference.max_error_percent:.2f} / "
            f"{reference.rms_error_percent:.2f} | " + " | ".join(cells) + " |"
        )
    lines.append("| worst score | | " + " | ".join(f"{worst[n]:.3f}" for n in names) + " |")
    return "\n".join(lines) + "\n"


def main(argv: Sequence[str] | None = None) -> int:
    """Entry point of ``tune_gains``."""
    parser = argparse.ArgumentParser(
        prog="tune_gains",
        description=(
            "Tune PBSMC or PID gains on the simulated plant (ROS-free): lockstep and the "
            "measured wall-clock latency profiles, scored on held-out cases."
        ),
    )
    parser.add_argument("kind", choices=sorted(BOUNDS))
    parser.add_argument("--maxiter", type=int, default=12)
    parser.add_argument("--popsize", type=int, default=6)
    parser.add_argument("--seed", type=int, default=0)
    parser.add_argument("--budget", type=float, default=3600.0, help="s of search at most")
    parser.add_argument(
        "--output", type=Path, default=None, help="parameter file (default <kind>_gains.yaml)"
    )
    parser.add_argument(
        "--quick", action="store_true", help="tune on the 4 Hz lockstep case only (a smoke test)"
    )
    parser.add_argument(
        "--start",
        type=Path,
        default=None,
        help="parameter file whose gains the search starts from (default: the node's defaults), "
        "e.g. an earlier run's output, to carry a search on",
    )
    parser.add_argument(
        "--draws",
        type=int,
        default=len(LATENCY_SEEDS),
        help="latency draws per wall-clock training case (seeds 0..N-1; the search's cost is "
        f"the worst of them; at most {FRESH_SEEDS[0]}: the fresh draws begin there)",
    )
    parser.add_argument(
        "--draw-statistic",
        choices=DRAW_STATISTICS,
        default="worst",
        help="a wall-clock case's score from its draws: the worst draw's (what the defaults "
        "were tuned on) or the mean; the cost is the worst case's score either way",
    )
    add_cluster_arguments(parser)
    args = parser.parse_args(argv)
    if not 1 <= args.draws <= FRESH_SEEDS[0]:
        parser.error(
            f"--draws must be 1-{FRESH_SEEDS[0]} (seeds from {FRESH_SEEDS[0]} on score the "
            f"result on draws the search never saw), got {args.draws}"
        )
    # the plant's 8 x 8 exponentials gain nothing from BLAS threads, and two searches side by
    # side with OpenBLAS's threads each spent 1.5 ms instead of 0.05 ms per exponential
    limit_blas_threads()
    defaults = default_gains(args.kind)
    start = dict(defaults)
    if args.start is not None:
        try:
            given = read_parameters_file(args.start).get(CONTROLLER_EXECUTABLES[args.kind], {})
        except ValueError as error:
            parser.error(str(error))
        if not set(given) & set(start):
            parser.error(f"{args.start}: no {CONTROLLER_EXECUTABLES[args.kind]} gains in it")
        start.update({n: float(v) for n, v in given.items() if n in start})
    training = with_seeds(training_cases(), tuple(range(args.draws)))
    if args.quick:
        training = [c for c in training if c.name == "sine 4 Hz, lockstep"]

    def progress(seconds: float, best: float, gains: dict[str, float]) -> None:
        shown = ", ".join(f"{n}={v:.4g}" for n, v in gains.items())
        print(f"  {seconds:6.0f} s  best cost {best:.3f}  {shown}", flush=True)

    try:
        tuning = tune(
            args.kind,
            training,
            start=start,
            seed=args.seed,
            popsize=args.popsize,
            maxiter=args.maxiter,
            budget=args.budget,
            progress=progress,
            workers=args.workers,
            scheduler=args.scheduler,
            statistic=args.draw_statistic,
        )
    except RuntimeError as error:  # the cluster could not be used
        print(f"tune_gains: {error}", file=sys.stderr)
        return 1
    output = args.output or Path(f"{args.kind}_gains.yaml")
    node = CONTROLLER_EXECUTABLES[args.kind]
    output.write_text(parameters_file({node: tuning.gains}), encoding="utf-8")
    print(
        f"{args.kind}: training cost {tuning.cost:.3f} (the start: {tuning.start_cost:.3f}; "
        f"the share of the open loop's error left in the worst case) after "
        f"{tuning.evaluations} evaluations, {tuning.seconds:.0f} s; "
        + (
            "converged (scipy's criterion: the spread of the population's costs under 1 % of "
            "their mean)"
            if tuning.converged
            else "stopped by --maxiter or --budget, not converged"
        )
    )
    gain_sets = {"defaults": defaults, "tuned": tuning.gains}
    if start != defaults:
        gain_sets = {"defaults": defaults, "start": start, "tuned": tuning.gains}
    statistic = args.draw_statistic
    print(f"\nscores: the {statistic} of each case's draws")
    print("\ntraining cases:\n" + score_table(args.kind, gain_sets, training, statistic), end="")
    held_out = held_out_cases()
    if args.quick:
        held_out = held_out[:1]
    print("\nheld-out cases:\n" + score_table(args.kind, gain_sets, held_out, statistic), end="")
    fresh = f"seeds {FRESH_SEEDS[0]}-{FRESH_SEEDS[-1]}"
    print(f"\nworst case on {len(FRESH_SEEDS)} latency draws the search never saw ({fresh}):")
    # every gain set and statistic from one batched simulation of each case set's fresh draws
    fresh_scores = {
        label: candidate_scores(list(gain_sets.values()), args.kind, with_seeds(cases, FRESH_SEEDS))
        for label, cases in (("training", training), ("held-out", held_out))
    }
    for n, name in enumerate(gain_sets):
        scores = [
            f"{label} ({stat}) {fresh_scores[label][stat][n]:.3f}"
            for stat in DRAW_STATISTICS
            for label in ("training", "held-out")
        ]
        print(f"  {name}: " + ", ".join(scores))
    print(f"tune_gains: {output} (give it to the node or the sweep with --params-file)")
    return 0
