"""Benchmark: closed-loop runs per second, one at a time against batched (the robustness map's).

A run is one law at its default gains tracking the reference generator's default 4 Hz sine for
the sweep's 2.25 s (2,251 samples at 1 kHz) on a plant drawn around Table 1 (every parameter
within +-30 %, seeded). Times, in one run:

- one at a time: :func:`~dea_controller.loop.closed_loop.simulate` (the controller a node runs,
  :class:`~dea_plant_sim.plant.DeaPlant`), PBSMC and PID on ``--single`` plants;
- batched: :func:`~dea_controller.experiments.robustness.plant_errors` on ``--batch`` plants
  (both laws through :func:`~dea_controller.loop.batch_loop.simulate_batch`, and eq. 17);
- the same on ``--workers`` local processes (:class:`~dea_plant_sim.parallel.ChunkedMap`).

Prints runs per second and the ratios, and the largest difference between the two paths'
e_m (and writes them to ``bench/results/``); asserts nothing about time.
"""

from __future__ import annotations

import argparse
import time

import numpy as np

from bench_results import Figure, Floor, write_results
from dea_controller.analysis.metrics import tracking_errors, whole_periods
from dea_controller.experiments.robustness import LAWS, draw_factors, plant, plant_errors
from dea_controller.experiments.sweep_plan import default_duration
from dea_controller.experiments.tuning_cases import AMPLITUDE, OFFSET
from dea_controller.loop.closed_loop import simulate
from dea_controller.loop.law_builders import build_controller
from dea_controller.loop.reference import SineTrajectory
from dea_interfaces.blas_threads import limit_blas_threads
from dea_plant_sim.parallel import ChunkedMap
from dea_plant_sim.plant import DeaPlant

FREQUENCY = 4.0


def one_at_a_time(factors: np.ndarray) -> np.ndarray:
    """(plants, laws) e_m of each law on each plant, one closed loop at a time."""
    period = 1.0 / FREQUENCY
    out = np.empty((len(factors), len(LAWS)))
    for b, row in enumerate(factors):
        for i, law in enumerate(LAWS):
            record = simulate(
                build_controller(law, {}),
                SineTrajectory(AMPLITUDE, OFFSET, FREQUENCY),
                default_duration(period),
                plant=DeaPlant(plant(row)),
            )
            window = whole_periods(record.time, period, skip=1)
            e = tracking_errors(record.measurement[window], record.reference[window])
            out[b, i] = e.max_error_percent
    return out


def main() -> None:
    """Time the paths on the same plants."""
    parser = argparse.ArgumentParser(description=__doc__)
    parser.add_argument("--batch", type=int, default=200, help="plants batched")
    parser.add_argument("--single", type=int, default=4, help="plants run one at a time")
    parser.add_argument("--workers", type=int, default=2, help="local processes")
    args = parser.parse_args()
    limit_blas_threads()
    factors = draw_factors(args.batch, seed=0)
    runs = len(LAWS)  # per plant

    start = time.perf_counter()
    single = one_at_a_time(factors[: args.single])
    single_rate = args.single * runs / (time.perf_counter() - start)

    plant_errors(list(factors[:1]), [FREQUENCY])  # the compiled plant step is loaded first
    start = time.perf_counter()
    batched = plant_errors(list(factors), [FREQUENCY]).reshape(args.batch, 2, runs)
    batched_rate = args.batch * runs / (time.perf_counter() - start)

    with ChunkedMap(plant_errors, ([FREQUENCY],), workers=args.workers) as pool:
        for _ in range(2):  # each process starts, imports and loads the compiled step first
            pool(list(factors[:2]))
        start = time.perf_counter()
        pooled = pool(list(factors))
        pooled_rate = args.batch * runs / (time.perf_counter() - start)

    difference = np.max(np.abs(batched[: args.single, 0] - single))
    print("closed-loop runs per second (a law, 4 Hz, 2,251 samples), this machine:")
    print(f"  one at a time (simulate):             {single_rate:8.2f}")
    print(
        f"  batched, {args.batch} plants (simulate_batch):  {batched_rate:8.2f}  "
        f"({batched_rate / single_rate:.1f}x one at a time)"
    )
    print(
        f"  batched on {args.workers} local processes:        {pooled_rate:8.2f}  "
        f"({pooled_rate / batched_rate:.2f}x one process, "
        f"{pooled_rate / single_rate:.1f}x one at a time)"
    )
    print(
        f"  largest difference of e_m, batched against one at a time: {difference:.1e} "
        f"points; the same on processes: {np.array_equal(pooled.reshape(batched.shape), batched)}"
    )
    alone = Floor("one at a time (simulate): runs/s", single_rate, "1/s")
    write_results(
        "batch_loop_bench",
        [
            Figure(f"batched, {args.batch} plants: runs/s", batched_rate, "1/s", alone),
            Figure(f"batched on {args.workers} processes: runs/s", pooled_rate, "1/s", alone),
            Figure("largest difference of e_m", float(difference), "percentage points"),
        ],
        details={"same_on_processes": bool(np.array_equal(pooled.reshape(batched.shape), batched))},
        note="The floor is the one-at-a-time path, timed in the same run.",
    )


if __name__ == "__main__":
    main()
