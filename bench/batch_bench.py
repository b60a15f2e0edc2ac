"""Benchmark: identification's loss evaluations per second, one at a time against batched.

The records are what ``identify`` fits (open-loop runs at 0.1, 1 and 4 Hz, 1 kHz, two periods
each, simulated on a plant off Table 1); the candidates are a search's
(each of the 14 parameters within a decade of Table 1, seeded). Times, in one run:

- today's path: :func:`dea_plant_sim.identification.loss`, one candidate at a time;
- the batched path: :func:`~dea_plant_sim.identification.loss_batch` on a generation's worth of
  candidates at once (``--batch``, 14 x 8 rounded up to a power of two by the Sobol start);
- the same batches on ``--workers`` local processes (:class:`~dea_plant_sim.parallel.ChunkedMap`).

The three are timed in turn, ``--rounds`` times (the machine is shared: a slow spell falls on
every path alike), after a first call of each that loads the compiled step (compiles it, the
first time on a machine) and starts the processes. Prints the median evaluations per second,
the ratios (of the medians, and of each round), and the largest difference between the two
paths' losses (and writes them to ``bench/results/``); asserts nothing about time.
"""

from __future__ import annotations

import argparse
import dataclasses
import time
import warnings
from collections.abc import Callable

import numpy as np

from bench_results import Figure, Floor, write_results
from dea_interfaces.blas_threads import limit_blas_threads
from dea_plant_sim.identification import (
    OpenLoopRecord,
    candidate_losses,
    loss,
    loss_batch,
)
from dea_plant_sim.model import DeaModelParams
from dea_plant_sim.parallel import ChunkedMap
from dea_plant_sim.plant import simulate_open_loop

DT = 1e-3
PERTURBED = dataclasses.replace(DeaModelParams(), k=38.0, d=0.55, eta3=4.0, k2=110.0)


def records() -> list[OpenLoopRecord]:
    """Open-loop runs from rest at 0.1, 1 and 4 Hz, two periods each.

    A raised-cosine voltage (1-1.87 kV), as the open loop applies for a sine reference.
    """
    made = []
    for frequency in (0.1, 1.0, 4.0):
        t = np.arange(0.0, 2.0 / frequency, DT)
        voltage = 1000.0 * np.sqrt(2.0 + 1.5 * np.sin(2 * np.pi * frequency * t - np.pi / 2))
        after = simulate_open_loop(voltage, DT, PERTURBED)
        displacement = np.concatenate(([0.0], after[:-1]))
        made.append(OpenLoopRecord(voltage, displacement, DT, frequency, f"{frequency:g} Hz"))
    return made


def candidates(count: int, seed: int) -> list[dict[str, float]]:
    """Every parameter within a decade of Table 1, log-uniform."""
    rng = np.random.default_rng(seed)
    base = DeaModelParams()
    return [
        {n: getattr(base, n) * 10.0 ** rng.uniform(-1, 1) for n in base.field_names()}
        for _ in range(count)
    ]


def one_at_a_time(params: list[DeaModelParams], data: list[OpenLoopRecord]) -> list[float]:
    """Today's path: each candidate's loss alone (inf for one that pulls in)."""
    losses = []
    for p in params:
        try:
            losses.append(loss(p, data))
        except RuntimeError:
            losses.append(np.inf)
    return losses


def rate(count: int, work: Callable[[], object]) -> float:
    """Evaluations per second of ``work``, which evaluates ``count``."""
    start = time.perf_counter()
    work()
    return count / (time.perf_counter() - start)


def main() -> None:
    """Time the paths on the same candidates, in turn, ``--rounds`` times."""
    parser = argparse.ArgumentParser(description=__doc__)
    parser.add_argument("--batch", type=int, default=128, help="candidates per batch")
    parser.add_argument("--single", type=int, default=8, help="candidates timed one at a time")
    parser.add_argument("--workers", type=int, default=2, help="local processes")
    parser.add_argument("--rounds", type=int, default=3, help="the paths timed in turn, rounds")
    args = parser.parse_args()
    limit_blas_threads()
    warnings.simplefilter("ignore", RuntimeWarning)  # candidates that pull in
    data = records()
    base = DeaModelParams()
    batch = candidates(args.batch, seed=0)
    params = [dataclasses.replace(base, **c) for c in batch]

    single = one_at_a_time(params[: args.single], data)
    batched = loss_batch(params, data)  # the compiled step is loaded (compiled, the first time)
    rates: dict[str, list[float]] = {"single": [], "batched": [], "pooled": []}
    with ChunkedMap(candidate_losses, (base, data, 1.0, 1.0), workers=args.workers) as pool:
        for _ in range(2):  # each process starts, imports and loads the compiled step first
            pooled = pool(batch)
        # in turn, so that a slow spell of this shared machine falls on every path alike
        for _ in range(args.rounds):
            rates["single"].append(
                rate(args.single, lambda: one_at_a_time(params[: args.single], data))
            )
            rates["batched"].append(rate(args.batch, lambda: loss_batch(params, data)))
            rates["pooled"].append(rate(args.batch, lambda: pool(batch)))

    finite = np.isfinite(single)
    difference = np.max(
        np.abs(batched[: args.single][finite] - np.asarray(single)[finite])
        / np.asarray(single)[finite]
    )
    median = {path: float(np.median(r)) for path, r in rates.items()}
    ratios = [b / s for b, s in zip(rates["batched"], rates["single"], strict=True)]
    pooled_ratios = [p / s for p, s in zip(rates["pooled"], rates["single"], strict=True)]
    print(
        f"loss evaluations per second, {len(data)} records (0.1, 1, 4 Hz), this machine, "
        f"median of {args.rounds} rounds (each path in turn):"
    )
    print(f"  one at a time (loss):                 {median['single']:8.1f}")
    print(
        f"  batched, {args.batch} at once (loss_batch):  {median['batched']:8.1f}  "
        f"({median['batched'] / median['single']:.1f}x one at a time; rounds "
        + ", ".join(f"{r:.1f}x" for r in ratios)
        + ")"
    )
    print(
        f"  batched on {args.workers} local processes:      {median['pooled']:8.1f}  "
        f"({median['pooled'] / median['batched']:.2f}x one process, "
        f"{median['pooled'] / median['single']:.1f}x one at a time; rounds "
        + ", ".join(f"{r:.1f}x" for r in pooled_ratios)
        + ")"
    )
    print(
        f"  largest relative difference of the losses, batched against one at a time: "
        f"{difference:.1e}; the same on processes: {np.array_equal(pooled, batched)}"
    )
    alone = Floor("one at a time (loss): evaluations/s", median["single"], "1/s")
    write_results(
        "batch_bench",
        [
            Figure(
                f"batched, {args.batch} at once: evaluations/s", median["batched"], "1/s", alone
            ),
            Figure(
                f"batched on {args.workers} processes: evaluations/s",
                median["pooled"],
                "1/s",
                alone,
            ),
            Figure("largest relative difference of the losses", float(difference), "1"),
        ],
        details={
            "rates": rates,
            "records": len(data),
            "same_on_processes": bool(np.array_equal(pooled, batched)),
        },
        note=(
            f"Medians of {args.rounds} rounds, each path in turn; the floor is the "
            "one-at-a-time path."
        ),
    )


if __name__ == "__main__":
    main()
