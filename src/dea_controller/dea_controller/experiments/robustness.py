"""``ros2 run dea_controller robustness_map``: both laws on plants drawn around Table 1.

The paper's claim is that PBSMC is model-free: it should not care much what the plant is. This
tests it on the simulated actuator. ``--plants`` plants are drawn around Table 1, every one of its
14 parameters scaled by its own factor, log-uniform in [1 - spread, 1 + spread] (seeded), and
both laws, at their default gains (the ones the nodes start with), track the reference
generator's default sine at the four frequencies of Table 3 on every plant, in lockstep,
through the batched closed loop (:func:`~dea_controller.loop.batch_loop.simulate_batch`),
optionally on local processes or a Dask cluster (:class:`~dea_plant_sim.parallel.ChunkedMap`).
e_m and e_rms (eq. 17) are measured as a sweep measures them (whole periods after the first,
:func:`~dea_controller.analysis.metrics.tracking_errors`).

Some drawn plants cannot follow the reference at all: the voltage that holds the reference's
peak at equilibrium (``k x = U^2 (b x^2 + c x + d)``) is above the amplifier's 4 kV, and no law
gets more out of the amplifier than its limit. Each plant's *reach* is that voltage over the
limit. How far a plant is from Table 1 is the RMS of its parameters' log factors, as a
percentage (exp(rms) - 1).

It writes, in ``--output``: ``robustness.csv`` (one row per plant: its factors, distance, reach
and its errors under each law at each frequency), ``robustness.md`` (the tables it prints: per
law and frequency, the error on Table 1's own plant, the distribution over the drawn plants, the
share whose error is more than twice Table 1's, and the lowest reach and smallest distance
among those; then PBSMC's e_m over PID's plant by plant) and ``robustness.png`` (each plant's
e_m over Table 1's against its reach, a panel per frequency). A plant that pulls in under a law
(its state non-finite) counts as an infinite error.
"""

from __future__ import annotations

import argparse
import csv
import sys
from collections.abc import Sequence
from dataclasses import dataclass
from functools import cached_property
from pathlib import Path

import numpy as np
from numpy.typing import NDArray

from dea_controller.analysis.metrics import tracking_errors, whole_periods
from dea_controller.experiments.sweep_plan import SINE_FREQUENCIES, default_duration
from dea_controller.experiments.tuning_cases import AMPLITUDE, OFFSET
from dea_controller.laws.catalogue import PBSMC, PID
from dea_controller.loop.batch_loop import simulate_batch
from dea_controller.loop.law_builders import build_batch_controller
from dea_controller.loop.reference import SineTrajectory
from dea_controller.loop.voltage_map import VoltageMap
from dea_interfaces.blas_threads import limit_blas_threads
from dea_interfaces.contract import DEFAULT_MAX_VOLTAGE
from dea_plant_sim.model import DeaModelParams, quasi_static_voltage
from dea_plant_sim.parallel import ChunkedMap, add_cluster_arguments

FloatArray = NDArray[np.float64]

LAWS = (PBSMC, PID)
SPREAD = 0.30  # +-30 % around Table 1
# plants simulated together: a 0.1 Hz run keeps (B, 20,001) arrays of samples, about 16 MB
# each at 100 plants; larger batches gain little (the step's cost is per plant already)
BATCH = 100
_TABLE_1 = DeaModelParams()


@dataclass(frozen=True)
class RobustnessMap:
    """The errors of each law at each frequency on each drawn plant, and on Table 1's.

    Attributes:
        factors: (N, 14) each plant's parameters over Table 1's, in field order.
        frequencies: Hz, the sines.
        e_m: (N, laws, frequencies) %, inf where the plant pulled in.
        e_rms: (N, laws, frequencies) %.
        nominal_e_m: (laws, frequencies) %, on Table 1's plant.
        nominal_e_rms: (laws, frequencies) %.

    """

    factors: FloatArray
    frequencies: tuple[float, ...]
    e_m: FloatArray
    e_rms: FloatArray
    nominal_e_m: FloatArray
    nominal_e_rms: FloatArray

    @cached_property
    def distance(self) -> FloatArray:
        """(N,) how far each plant is from Table 1: exp(RMS of the log factors) - 1."""
        distance: FloatArray = np.expm1(np.sqrt(np.mean(np.log(self.factors) ** 2, axis=1)))
        return distance

    @cached_property
    def reach(self) -> FloatArray:
        """(N,) the voltage that holds the reference's peak at equilibrium, over the limit."""
        peak = OFFSET + AMPLITUDE
        return np.array(
            [
                quasi_static_voltage(peak, plant(f).to_si()) / DEFAULT_MAX_VOLTAGE
                for f in self.factors
            ]
        )


def draw_factors(count: int, spread: float = SPREAD, seed: int = 0) -> FloatArray:
    """(count, 14) factors, each log-uniform in [1 - spread, 1 + spread], seeded."""
    if not 0.0 < spread < 1.0:
        msg = f"spread must be in (0, 1), got {spread}"
        raise ValueError(msg)
    if count < 1:
        msg = f"count must be >= 1, got {count}"
        raise ValueError(msg)
    rng = np.random.default_rng(seed)
    size = (count, len(DeaModelParams.field_names()))
    return np.exp(rng.uniform(np.log(1.0 - spread), np.log(1.0 + spread), size))


def plant(factors: FloatArray) -> DeaModelParams:
    """Table 1 with each parameter multiplied by its factor."""
    names = DeaModelParams.field_names()
    return DeaModelParams(
        **{n: getattr(_TABLE_1, n) * float(f) for n, f in zip(names, factors, strict=True)}
    )


def plant_errors(factor_rows: Sequence[FloatArray], frequencies: Sequence[float]) -> FloatArray:
    """(B, 2 x laws x frequencies): each plant's e_m then e_rms, law-major (a ChunkedMap fn).

    The plants go through the batched loop :data:`BATCH` at a time; each loop's numbers do not
    depend on the batch it is in, so they do not depend on how the plants were split either.
    """
    rows = []
    for start in range(0, len(factor_rows), BATCH):
        plants = [plant(f) for f in factor_rows[start : start + BATCH]]
        errors = np.empty((len(plants), 2, len(LAWS), len(frequencies)))
        for i, law in enumerate(LAWS):
            for j, frequency in enumerate(frequencies):
                errors[:, :, i, j] = _errors(law, frequency, plants)
        rows.append(errors.reshape(len(plants), -1))
    return np.concatenate(rows)


def _errors(law: str, frequency: float, plants: list[DeaModelParams]) -> FloatArray:
    """(B, 2) e_m, e_rms of ``law`` at its default gains on each plant, %; inf if it failed."""
    vmap = VoltageMap()
    period = 1.0 / frequency
    record = simulate_batch(
        build_batch_controller(law, [{}] * len(plants), vmap),
        SineTrajectory(AMPLITUDE, OFFSET, frequency),
        default_duration(period),
        plants,
        voltage_map=vmap,
    )
    window = whole_periods(record.time, period, skip=1)
    out = np.full((len(plants), 2), np.inf)
    for b in range(len(plants)):
        if not record.failed[b]:
            e = tracking_errors(record.measurement[b, window], record.reference[b, window])
            out[b] = (e.max_error_percent, e.rms_error_percent)
    return out


def robustness_map(
    count: int,
    *,
    spread: float = SPREAD,
    seed: int = 0,
    frequencies: Sequence[float] = SINE_FREQUENCIES,
    workers: int = 1,
    scheduler: str | None = None,
) -> RobustnessMap:
    """Draw ``count`` plants and measure both laws on each (and on Table 1's own)."""
    factors = draw_factors(count, spread, seed)
    frequencies = tuple(float(f) for f in frequencies)
    shape = (2, len(LAWS), len(frequencies))
    nominal = plant_errors([np.ones(factors.shape[1])], frequencies).reshape(shape)
    with ChunkedMap(plant_errors, (frequencies,), workers=workers, scheduler=scheduler) as run:
        errors = run(list(factors)).reshape((count, *shape))
    return RobustnessMap(
        factors=factors,
        frequencies=frequencies,
        e_m=errors[:, 0],
        e_rms=errors[:, 1],
        nominal_e_m=nominal[0],
        nominal_e_rms=nominal[1],
    )


def table(result: RobustnessMap) -> str:
    """The map as a Markdown table: per law and frequency, Table 1's error and the drawn ones'.

    For the plants whose error is more than twice Table 1's: the lowest reach among them (how
    close to the amplifier's limit a plant must be for its error to double) and the smallest
    distance from Table 1.
    """
    lines = [
        "| law | f (Hz) | metric | Table 1 | median | p90 | p99 | max | > 2x Table 1 "
        "| lowest reach of those | smallest distance of those |",
        "|---|---|---|---|---|---|---|---|---|---|---|",
    ]
    distance, reach = result.distance, result.reach
    for i, law in enumerate(LAWS):
        for j, frequency in enumerate(result.frequencies):
            for metric, values, nominal in (
                ("e_m", result.e_m[:, i, j], result.nominal_e_m[i, j]),
                ("e_rms", result.e_rms[:, i, j], result.nominal_e_rms[i, j]),
            ):
                doubled = values > 2.0 * nominal
                quantiles = np.quantile(values, [0.5, 0.9, 0.99, 1.0])
                lowest, smallest = (
                    (
                        f"{float(np.min(reach[doubled])):.3f}",
                        f"{100 * float(np.min(distance[doubled])):.1f} %",
                    )
                    if doubled.any()
                    else ("-", "-")
                )
                lines.append(
                    f"| {law} | {frequency:g} | {metric} | {nominal:.3f} % | "
                    + " | ".join(f"{q:.3f} %" for q in quantiles)
                    + f" | {100 * float(np.mean(doubled)):.1f} % | {lowest} | {smallest} |"
                )
    return "\n".join(lines)


def comparison(result: RobustnessMap, headroom: float = 0.1) -> str:
    """PBSMC against PID plant by plant: e_m's ratio, on all plants and on those with headroom.

    ``headroom``: the plants whose reach is at most 1 - headroom (the amplifier not the limit).
    """
    pbsmc, pid = LAWS.index(PBSMC), LAWS.index(PID)
    roomy = result.reach <= 1.0 - headroom
    lines = [
        "| f (Hz) | plants | e_m PBSMC / PID: median | p5 | p95 | PBSMC lower on |",
        "|---|---|---|---|---|---|",
    ]
    for j, frequency in enumerate(result.frequencies):
        ratio = result.e_m[:, pbsmc, j] / result.e_m[:, pid, j]
        for label, chosen in (("all", np.ones_like(roomy)), (f"reach <= {1 - headroom:g}", roomy)):
            if not chosen.any():
                continue
            r = ratio[chosen]
            q5, q50, q95 = np.quantile(r, [0.05, 0.5, 0.95])
            lines.append(
                f"| {frequency:g} | {label} ({int(chosen.sum())}) | {q50:.3f} | {q5:.3f} | "
                f"{q95:.3f} | {100 * float(np.mean(r < 1.0)):.1f} % |"
            )
    return "\n".join(lines)


def summary(result: RobustnessMap, spread: float, seed: int) -> str:
    """What was drawn, and how many plants are out of the amplifier's reach."""
    out = int(np.sum(result.reach > 1.0))
    count = result.factors.shape[0]
    return (
        f"{count} plants, each of Table 1's {result.factors.shape[1]} parameters within "
        f"+-{100 * spread:g} % (log-uniform, seed {seed}); both laws at their default gains, "
        f"lockstep. {out} of {count} plants ({100 * out / count:.1f} %) need more than "
        f"{DEFAULT_MAX_VOLTAGE:g} V to hold the reference's peak; distances from Table 1 "
        f"{100 * float(np.min(result.distance)):.1f}-{100 * float(np.max(result.distance)):.1f} %."
    )


def write_csv(result: RobustnessMap, path: Path) -> None:
    """One row per plant: its factors, distance and reach, then e_m and e_rms per law and f."""
    names = DeaModelParams.field_names()
    columns = [
        f"{metric}_{law}_{frequency:g}hz"
        for law in LAWS
        for frequency in result.frequencies
        for metric in ("e_m", "e_rms")
    ]
    distance, reach = result.distance, result.reach
    with path.open("w", newline="") as stream:
        writer = csv.writer(stream)
        writer.writerow([f"{n}_factor" for n in names] + ["distance", "reach", *columns])
        for k in range(result.factors.shape[0]):
            errors = [
                float(values[k, i, j])
                for i in range(len(LAWS))
                for j in range(len(result.frequencies))
                for values in (result.e_m, result.e_rms)
            ]
            writer.writerow(
                [f"{f:.6f}" for f in result.factors[k]]
                + [f"{distance[k]:.6f}", f"{reach[k]:.6f}"]
                + [f"{e:.6g}" for e in errors]
            )


def figure(result: RobustnessMap, path: Path) -> None:
    """Each plant's e_m over Table 1's against its reach, a panel per frequency."""
    from matplotlib.figure import Figure  # only the command draws

    fig = Figure(figsize=(3.2 * len(result.frequencies), 3.4), layout="constrained")
    axes = fig.subplots(1, len(result.frequencies), sharey=True, squeeze=False)[0]
    reach = result.reach
    for j, (ax, frequency) in enumerate(zip(axes, result.frequencies, strict=True)):
        for i, law in enumerate(LAWS):
            ratio = result.e_m[:, i, j] / result.nominal_e_m[i, j]
            ax.scatter(reach, np.minimum(ratio, 1e3), s=4, alpha=0.5, label=law)
        ax.axhline(2.0, color="black", linewidth=0.8, linestyle="--")
        ax.axvline(1.0, color="grey", linewidth=0.8, linestyle=":")
        ax.set_yscale("log")
        ax.set_title(f"{frequency:g} Hz")
        ax.set_xlabel("voltage for the peak / 4 kV")
    axes[0].set_ylabel("e_m / e_m on Table 1")
    axes[0].legend(loc="upper left", markerscale=3)
    fig.savefig(path, dpi=120)


def main(argv: Sequence[str] | None = None) -> int:
    """Entry point of the ``robustness_map`` executable."""
    parser = argparse.ArgumentParser(prog="robustness_map", description=__doc__.split("\n")[0])
    parser.add_argument("--plants", type=int, default=1000, help="plants to draw (default 1000)")
    parser.add_argument(
        "--spread", type=float, default=SPREAD, help="each parameter within +-spread (0.3)"
    )
    parser.add_argument("--seed", type=int, default=0, help="the draw's seed")
    parser.add_argument(
        "--frequencies",
        type=float,
        nargs="+",
        default=list(SINE_FREQUENCIES),
        help="Hz (Table 3's by default)",
    )
    parser.add_argument("--output", type=Path, default=Path("robustness"), help="directory")
    add_cluster_arguments(parser)
    args = parser.parse_args(argv)
    if args.plants < 1 or not 0.0 < args.spread < 1.0:
        parser.error("--plants must be >= 1 and --spread in (0, 1)")
    if any(not f > 0.0 for f in args.frequencies):
        parser.error("--frequencies must be positive")
    limit_blas_threads()
    result = robustness_map(
        args.plants,
        spread=args.spread,
        seed=args.seed,
        frequencies=args.frequencies,
        workers=args.workers,
        scheduler=args.scheduler,
    )
    args.output.mkdir(parents=True, exist_ok=True)
    text = f"{table(result)}\n\n{comparison(result)}"
    head = summary(result, args.spread, args.seed)
    (args.output / "robustness.md").write_text(f"{head}\n\n{text}\n")
    write_csv(result, args.output / "robustness.csv")
    figure(result, args.output / "robustness.png")
    print(head)
    print(text)
    print(f"wrote {args.output}/robustness.md, robustness.csv and robustness.png")
    return 0


if __name__ == "__main__":
    sys.exit(main())
