"""``ros2 run dea_controller tune_gains pbsmc|pid``: the gains, tuned on the simulated plant.

A ROS-free global search (the module's functions) and its command line, which writes the gains
as a parameter file for the controller node and prints the errors before and after.

Both laws get the same optimiser (scipy's differential evolution, fixed seed), the same budget,
the same references (sines of the reference generator's default amplitude and offset at the
given frequencies) and the same cost: the worst, over the frequencies, of e_m and e_rms
(eq. 17) each divided by the paper's PBSMC figure at that frequency (Table 3), measured over
whole periods after the first in the ROS-free closed loop (:mod:`dea_controller.loop.closed_loop`),
which is what the lockstep nodes compute. The search is over the gains' logarithms, within
``BOUNDS``; it may start from given gains (they join the first population).
"""

from __future__ import annotations

import argparse
import math
from collections.abc import Callable, Mapping, Sequence
from dataclasses import dataclass
from pathlib import Path

from dea_controller.analysis.metrics import TrackingErrors, tracking_errors, whole_periods
from dea_controller.analysis.paper import PAPER_TABLE_3
from dea_controller.laws.catalogue import CONTROLLER_EXECUTABLES
from dea_controller.loop.closed_loop import simulate
from dea_controller.loop.law_builders import LAWS, build_controller
from dea_controller.loop.reference import SineTrajectory
from dea_controller.loop.voltage_map import VoltageMap
from dea_controller.recording.bag_writer import parameters_file
from dea_plant_sim.log_search import log_space_search

AMPLITUDE, OFFSET = 1.0e-4, 1.5e-4  # m: the reference generator's defaults
PAPER_PBSMC = PAPER_TABLE_3["pbsmc"]
VOLTAGE_MAP = VoltageMap()
FAILED = 1e3  # the cost of a loop that left the model's domain

# log10 bounds of the searched gains (SI units)
BOUNDS: dict[str, dict[str, tuple[float, float]]] = {
    "pbsmc": {
        "lambda_": (-4.0, -1.0),
        "force_bound": (math.log10(0.2 * VOLTAGE_MAP.max_force), math.log10(VOLTAGE_MAP.max_force)),
        "kp": (0.0, 3.5),
        "ki": (2.0, 6.5),
        "kd": (-4.0, 0.0),
    },
    "pid": {"kp": (0.0, 3.5), "ki": (2.0, 6.5), "kd": (-4.0, 0.0)},
}


def errors_at(
    kind: str, gains: Mapping[str, float], frequency: float, periods: int
) -> TrackingErrors:
    """e_m, e_rms over ``periods`` whole periods after the first, at ``frequency`` Hz."""
    record = simulate(
        build_controller(kind, gains, VOLTAGE_MAP),
        SineTrajectory(AMPLITUDE, OFFSET, frequency),
        (periods + 1) / frequency,
    )
    window = whole_periods(record.time, 1.0 / frequency, skip=1)
    return tracking_errors(record.measurement[window], record.reference[window])


def cost(kind: str, gains: Mapping[str, float], frequencies: Sequence[float]) -> float:
    """Worst ratio of our e_m / e_rms to the paper's PBSMC row; ``FAILED`` if the loop fails."""
    worst = 0.0
    for f in frequencies:
        try:
            e = errors_at(kind, gains, f, periods=1)
        except (RuntimeError, ValueError):  # unstable, or gains the law refuses
            return FAILED
        paper_m, paper_rms = PAPER_PBSMC[f]
        worst = max(worst, e.max_error_percent / paper_m, e.rms_error_percent / paper_rms)
    return worst if math.isfinite(worst) else FAILED


@dataclass(frozen=True)
class Tuning:
    """What the search found."""

    kind: str
    gains: dict[str, float]
    cost: float
    start_cost: float | None  # of the given starting gains
    evaluations: int
    seconds: float


def tune(
    kind: str,
    frequencies: Sequence[float] = (0.5, 1.0, 4.0),
    *,
    start: Mapping[str, float] | None = None,
    seed: int = 0,
    popsize: int = 6,
    maxiter: int = 12,
    budget: float = 3600.0,
    progress: Callable[[float, float, dict[str, float]], None] | None = None,
) -> Tuning:
    """Search the gains of ``kind`` (``pbsmc`` or ``pid``) that minimise :func:`cost`."""
    if kind not in BOUNDS:
        msg = f"kind must be one of {', '.join(BOUNDS)}, got {kind!r}"
        raise ValueError(msg)
    unknown = [f for f in frequencies if f not in PAPER_PBSMC]
    if unknown or not frequencies:
        msg = f"frequencies must be some of {sorted(PAPER_PBSMC)} Hz (Table 3), got {unknown}"
        raise ValueError(msg)
    start_cost = None if start is None else cost(kind, dict(start), frequencies)
    found = log_space_search(
        lambda gains: cost(kind, gains, frequencies),
        BOUNDS[kind],
        start=start,
        seed=seed,
        popsize=popsize,
        maxiter=maxiter,
        budget=budget,
        progress=None if progress is None else lambda _g, best, gains, t: progress(t, best, gains),
    )
    return Tuning(
        kind=kind,
        gains=found.values,
        cost=found.cost,
        start_cost=start_cost,
        evaluations=found.evaluations,
        seconds=found.seconds,
    )


def default_gains(kind: str) -> dict[str, float]:
    """The node's default gains of ``kind`` (its parameters' defaults)."""
    defaults = {spec.name: spec.default for spec in LAWS[kind].parameters}
    return {n: float(defaults[n]) for n in BOUNDS[kind]}


def before_after(kind: str, before: Mapping[str, float], after: Mapping[str, float]) -> str:
    """Markdown: e_m / e_rms at every Table 3 frequency, before and after, and the paper's."""
    lines = [
        "| f (Hz) | before: e_m / e_rms (%) | after: e_m / e_rms (%) | paper PBSMC |",
        "|---|---|---|---|",
    ]
    for f, (paper_m, paper_rms) in PAPER_PBSMC.items():
        cells = []
        for gains in (before, after):
            try:
                e = errors_at(kind, gains, f, periods=2)
                cells.append(f"{e.max_error_percent:.2f} / {e.rms_error_percent:.2f}")
            except (RuntimeError, ValueError) as error:
                cells.append(f"fails ({type(error).__name__})")
        lines.append(f"| {f:g} | {cells[0]} | {cells[1]} | {paper_m:.2f} / {paper_rms:.2f} |")
    return "\n".join(lines) + "\n"


def main(argv: Sequence[str] | None = None) -> int:
    """Entry point of ``tune_gains``."""
    parser = argparse.ArgumentParser(
        prog="tune_gains",
        description="Tune PBSMC or PID gains on the simulated plant (lockstep loop, ROS-free).",
    )
    parser.add_argument("kind", choices=sorted(BOUNDS))
    parser.add_argument(
        "--frequencies", nargs="+", type=float, default=[0.5, 1.0, 4.0], help="Hz, of Table 3"
    )
    parser.add_argument("--maxiter", type=int, default=12)
    parser.add_argument("--popsize", type=int, default=6)
    parser.add_argument("--seed", type=int, default=0)
    parser.add_argument("--budget", type=float, default=3600.0, help="s of search at most")
    parser.add_argument(
        "--output", type=Path, default=None, help="parameter file (default <kind>_gains.yaml)"
    )
    args = parser.parse_args(argv)
    start = default_gains(args.kind)

    def progress(seconds: float, best: float, gains: dict[str, float]) -> None:
        shown = ", ".join(f"{n}={v:.4g}" for n, v in gains.items())
        print(f"  {seconds:6.0f} s  best cost {best:.3f}  {shown}", flush=True)

    try:
        tuning = tune(
            args.kind,
            tuple(args.frequencies),
            start=start,
            seed=args.seed,
            popsize=args.popsize,
            maxiter=args.maxiter,
            budget=args.budget,
            progress=progress,
        )
    except ValueError as error:
        parser.error(str(error))
    output = args.output or Path(f"{args.kind}_gains.yaml")
    node = CONTROLLER_EXECUTABLES[args.kind]
    output.write_text(parameters_file({node: tuning.gains}), encoding="utf-8")
    print(
        f"{args.kind}: cost {tuning.cost:.3f} (the defaults: {tuning.start_cost:.3f}; 1.0 is the "
        f"paper's PBSMC row) after {tuning.evaluations} runs, {tuning.seconds:.0f} s"
    )
    print(before_after(args.kind, start, tuning.gains), end="")
    print(f"tune_gains: {output} (give it to the node or the sweep with --params-file)")
    return 0
