"""``ros2 run dea_controller tune_gains pbsmc|pid``: one robust tuning procedure for both laws.

A ROS-free global search and this, its command line, which writes the gains as a parameter
file for the controller node and prints how they score. The cases are
:mod:`~dea_controller.experiments.tuning_cases`, the cost
:mod:`~dea_controller.experiments.tuning_cost`, the search
:mod:`~dea_controller.experiments.tuning_search` and the printed scores
:mod:`~dea_controller.experiments.tuning_table`.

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

The gains are then scored on *held-out* cases the search never saw
(:func:`~.tuning_cases.held_out_cases`: other frequencies, a triangle, the perturbed plant of
``dea_plant_sim/config``), under the same three conditions. PBSMC's force bound F is searched
from 1 % of the force the amplifier can deliver up to that force, so the search may let it bind.
"""

from __future__ import annotations

import argparse
import sys
from collections.abc import Sequence
from pathlib import Path

from dea_controller.experiments.tuning_cases import (
    FRESH_SEEDS,
    LATENCY_SEEDS,
    held_out_cases,
    training_cases,
    with_seeds,
)
from dea_controller.experiments.tuning_cost import DRAW_STATISTICS, candidate_scores
from dea_controller.experiments.tuning_search import BOUNDS, TUNING_SEARCH, default_gains, tune
from dea_controller.experiments.tuning_table import score_table
from dea_controller.laws.catalogue import CONTROLLER_EXECUTABLES
from dea_controller.recording.parameter_files import parameters_file, read_parameters_file
from dea_interfaces.blas_threads import limit_blas_threads
from dea_plant_sim.log_search import add_search_arguments, search_keywords
from dea_plant_sim.parallel import add_cluster_arguments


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
    add_search_arguments(parser, TUNING_SEARCH)
    parser.add_argument(
        "--output", type=Path, default=None, help="parameter file (default <kind>_gains.yaml)"
    )
    parser.add_argument(
        "--quick",
        action="store_true",
        help="tune on the 4 Hz lockstep case only, score the shortest held-out case (a smoke test)",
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
            progress=progress,
            statistic=args.draw_statistic,
            **search_keywords(args, TUNING_SEARCH),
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
        held_out = [min(held_out, key=lambda c: c.period * (c.periods + 1) * len(c.seeds))]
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
