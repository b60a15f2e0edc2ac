"""Benchmark: identification's loss evaluations per second, one at a time against batched.

The records are what ``identify`` fits (open-loop runs at 0.1, 1 and 4 Hz, 1 kHz, two periods
each, simulated on a plant off Table 1); the candidates are a search's
(each of the 14 parameters within a decade of Table 1, seeded). Times, in one run:

- today's path: :func:`dea_plant_sim.identification.loss`, one candidate at a time;
- the batched path: :func:`~dea_plant_sim.identification.loss_batch` on a generation's worth of
  candidates at once (``--batch``, 14 x 8 rounded up to a power of two by the Sobol start);
- the same batches on ``--workers`` local processes (:class:`~dea_plant_sim.parallel.ChunkedMap`).

Prints evaluations per second and the ratios, and the largest difference between the two
paths' losses; asserts nothing about time.
"""

from __future__ import annotations

import argparse
import dataclasses
import time
import warnings

import numpy as np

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


def main() -> None:
    """Time both paths on the same candidates."""
    parser = argparse.ArgumentParser(description=__doc__)
    parser.add_argument("--batch", type=int, default=128, help="candidates per batch")
    parser.add_argument("--single", type=int, default=8, help="candidates timed one at a time")
    parser.add_argument("--workers", type=int, default=2, help="local processes")
    args = parser.parse_args()
    limit_blas_threads()
    warnings.simplefilter("ignore", RuntimeWarning)  # candidates that pull in
    data = records()
    base = DeaModelParams()
    batch = candidates(args.batch, seed=0)
    params = [dataclasses.replace(base, **c) for c in batch]

    start = time.perf_counter()
    single = []
    for p in params[: args.single]:
        try:
            single.append(loss(p, data))
        except RuntimeError:
            single.append(np.inf)
    one_at_a_time = args.single / (time.perf_counter() - start)

    start = time.perf_counter()
    batched = loss_batch(params, data)
    in_batches = args.batch / (time.perf_counter() - start)

    with ChunkedMap(candidate_losses, (base, data, 1.0, 1.0), workers=args.workers) as pool:
        pool(batch[:8])  # the processes start and import before the clock starts
        start = time.perf_counter()
        pooled = pool(batch)
        on_processes = args.batch / (time.perf_counter() - start)

    finite = np.isfinite(single)
    difference = np.max(
        np.abs(batched[: args.single][finite] - np.asarray(single)[finite])
        / np.asarray(single)[finite]
    )
    print(f"loss evaluations per second, {len(data)} records (0.1, 1, 4 Hz), this machine:")
    print(f"  one at a time (loss):               {one_at_a_time:8.1f}")
    print(
        f"  batched, {args.batch} at once (loss_batch):  {in_batches:8.1f}  "
        f"({in_batches / one_at_a_time:.1f}x one at a time)"
    )
    print(
        f"  batched on {args.workers} local processes:      {on_processes:8.1f}  "
        f"({on_processes / in_batches:.2f}x one process, "
        f"{on_processes / one_at_a_time:.1f}x one at a time)"
    )
    print(
        f"  largest relative difference of the losses, batched against one at a time: "
        f"{difference:.1e}; the same on processes: {np.array_equal(pooled, batched)}"
    )


if __name__ == "__main__":
    main()
