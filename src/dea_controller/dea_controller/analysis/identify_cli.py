"""``ros2 run dea_controller identify BAG_OR_SWEEP...``: eq. (15)'s parameters from open-loop bags.

The open-loop runs among the bags (controller ``open_loop``: voltage in, displacement out) become
records of :mod:`dea_plant_sim.identification`; those at ``--hold-out`` frequencies are kept
out of the fit and only checked. Writes, in ``--output``:

- ``identified_plant.yaml``: the parameters as a ROS parameter file for ``plant_sim``;
- ``table2.md``: the paper's Table 2 for the identified model (e_m and e_rms of eq. (17) of
  the model, simulated from rest at the bags' own sample rate, against each bag, fitted and
  held-out frequencies marked), and each parameter against the starting values (Table 1) and,
  with ``--truth`` (a parameter file of the plant that made the bags), against the truth.
"""

from __future__ import annotations

import argparse
import math
import sys
from collections.abc import Sequence
from pathlib import Path

import numpy as np

from dea_controller.analysis.bag_metrics import run_series
from dea_controller.analysis.metrics import tracking_errors
from dea_controller.laws.catalogue import OPEN_LOOP
from dea_controller.recording.bag_reader import BagError, expand_bags
from dea_controller.recording.parameter_files import parameters_file, read_parameters_file
from dea_interfaces.blas_threads import limit_blas_threads
from dea_plant_sim.identification import (
    IDENTIFY_SEARCH,
    PARAMETERS,
    Fit,
    OpenLoopRecord,
    identify,
    predict,
)
from dea_plant_sim.log_search import add_search_arguments, search_keywords
from dea_plant_sim.model import DeaModelParams
from dea_plant_sim.parallel import add_cluster_arguments

EXACT = 10**9  # steps per period: one simulation step per sample


def record_of(bag: Path) -> OpenLoopRecord | None:
    """The bag's open-loop run as a record from rest, or None if it is not an open-loop run."""
    series = run_series(bag, skip=0, with_voltage=True)  # the whole run, from rest
    if series.controller != OPEN_LOOP:
        return None
    assert series.voltage is not None
    voltage = series.voltage.copy()
    missing = ~np.isfinite(voltage)  # a sample nobody answered: the previous voltage held
    for i in np.flatnonzero(missing):
        voltage[i] = voltage[i - 1] if i > 0 else 0.0
    dt = float(np.median(np.diff(series.time)))
    return OpenLoopRecord(voltage, series.displacement, dt, series.frequency, bag.name)


def plant_params_file(path: Path, node: str = "plant_sim") -> DeaModelParams:
    """Eq. (15)'s parameters from ``node``'s section of a ROS parameter file (others: Table 1).

    Raises ValueError with the reason for a file that is missing, not YAML, or has no section.
    """
    sections = read_parameters_file(path)
    if node not in sections:
        msg = f"{path}: no {node}: ros__parameters: section"
        raise ValueError(msg)
    values = sections[node]
    return DeaModelParams(**{n: float(values[n]) for n in PARAMETERS if n in values})


def table2(
    fit: Fit,
    fitted: Sequence[OpenLoopRecord],
    held_out: Sequence[OpenLoopRecord],
    start: DeaModelParams,
    truth: DeaModelParams | None,
) -> str:
    """Markdown: the model's errors against each record, and the parameters."""
    lines = [
        "| record | f (Hz) | used for | e_m (%) | e_rms (%) |",
        "|---|---|---|---|---|",
    ]
    worst = (0.0, 0.0)
    for role, records in (("fit", fitted), ("held out", held_out)):
        for record in sorted(records, key=lambda r: r.frequency):
            exact = OpenLoopRecord(
                record.voltage, record.displacement, record.dt, record.frequency, record.name, EXACT
            )
            e = tracking_errors(record.displacement, predict(fit.params, exact))
            worst = (max(worst[0], e.max_error_percent), max(worst[1], e.rms_error_percent))
            lines.append(
                f"| {record.name} | {record.frequency:g} | {role} | {e.max_error_percent:.2f} | "
                f"{e.rms_error_percent:.2f} |"
            )
    lines += [
        "",
        f"Worst: e_m {worst[0]:.2f} %, e_rms {worst[1]:.2f} % (the paper's Table 2: e_m <= 7.78 "
        "%, e_rms <= 4.12 %; its text claims <= 5 % and <= 2 %).",
        "",
        f"Search: loss (16) {fit.loss:.4g} after {fit.evaluations} evaluations, "
        f"{fit.generations} generations, {fit.seconds:.0f} s"
        + (" (stopped by the time budget)" if fit.stopped_by_budget else "")
        + (" (converged)" if fit.converged else "")
        + ".",
        "",
        "| parameter | identified | start (Table 1) |"
        + (" truth | identified / truth |" if truth else ""),
        "|---|---|---|" + ("---|---|" if truth else ""),
    ]
    for name in PARAMETERS:
        value, first = getattr(fit.params, name), getattr(start, name)
        row = f"| {name} | {value:.5g} | {first:.5g} |"
        if truth is not None:
            true = getattr(truth, name)
            row += f" {true:.5g} | {value / true:.3f} |"
        lines.append(row)
    return "\n".join(lines) + "\n"


def main(argv: Sequence[str] | None = None) -> int:
    """Entry point of ``identify``."""
    parser = argparse.ArgumentParser(
        prog="identify", description="Fit eq. (15) to open-loop bags (loss (16))."
    )
    parser.add_argument("bags", nargs="+", type=Path, help="bags, or folders of bags (a sweep)")
    parser.add_argument(
        "--hold-out", nargs="*", type=float, default=[0.5], help="Hz kept out of the fit"
    )
    parser.add_argument("--free", nargs="+", default=list(PARAMETERS), choices=PARAMETERS)
    parser.add_argument("--start", type=Path, help="plant_sim parameter file to start from")
    parser.add_argument("--truth", type=Path, help="plant_sim parameter file of the true plant")
    parser.add_argument("--bounds-factor", type=float, default=10.0, help="search start/F..start*F")
    add_search_arguments(parser, IDENTIFY_SEARCH)
    parser.add_argument(
        "--tol",
        type=float,
        default=IDENTIFY_SEARCH.tol,
        help="converged once the population's losses spread by at most tol x their mean",
    )
    parser.add_argument("--w1", type=float, default=1.0, help="weight of the mean squared error")
    parser.add_argument("--w2", type=float, default=1.0, help="weight of the largest error")
    parser.add_argument("--output", type=Path, default=Path("identification"))
    add_cluster_arguments(parser)
    args = parser.parse_args(argv)
    limit_blas_threads()  # the plant's small exponentials gain nothing from BLAS threads
    fitted: list[OpenLoopRecord] = []
    held_out: list[OpenLoopRecord] = []
    for bag in expand_bags(args.bags):
        try:
            record = record_of(bag)
        except (BagError, ValueError) as error:
            print(f"identify: {bag} left out: {error}", file=sys.stderr)
            continue
        if record is None:
            print(f"identify: {bag} left out: not an open-loop run")
            continue
        hold = any(math.isclose(record.frequency, f, rel_tol=1e-6) for f in args.hold_out)
        (held_out if hold else fitted).append(record)
    if not fitted:
        print("identify: no open-loop bag to fit", file=sys.stderr)
        return 1
    try:
        start = plant_params_file(args.start) if args.start else DeaModelParams()
        truth = plant_params_file(args.truth) if args.truth else None
    except ValueError as error:
        print(f"identify: {error}", file=sys.stderr)
        return 2
    print(
        f"identify: fitting {', '.join(args.free)} to {len(fitted)} records "
        f"({', '.join(f'{r.frequency:g} Hz' for r in fitted)}), {len(held_out)} held out"
    )

    def progress(generation: int, best: float, seconds: float) -> None:
        print(f"  generation {generation}: loss {best:.4g} after {seconds:.0f} s", flush=True)

    try:
        fit = identify(
            fitted,
            start=start,
            free=args.free,
            bounds_factor=args.bounds_factor,
            w1=args.w1,
            w2=args.w2,
            progress=progress,
            **search_keywords(args, IDENTIFY_SEARCH),
        )
    except ValueError as error:
        print(f"identify: {error}", file=sys.stderr)
        return 2
    except RuntimeError as error:  # the cluster could not be used
        print(f"identify: {error}", file=sys.stderr)
        return 1
    args.output.mkdir(parents=True, exist_ok=True)
    values = {n: float(getattr(fit.params, n)) for n in PARAMETERS}
    (args.output / "identified_plant.yaml").write_text(
        parameters_file({"plant_sim": values}), encoding="utf-8"
    )
    table = table2(fit, fitted, held_out, start, truth)
    (args.output / "table2.md").write_text(table, encoding="utf-8")
    print(table)
    print(f"identify: {args.output / 'identified_plant.yaml'}, {args.output / 'table2.md'}")
    return 0


if __name__ == "__main__":
    sys.exit(main())
