"""Benchmark: the gain search's candidate evaluations per second, one at a time against batched.

A candidate is a PID or PBSMC gain set drawn within the search's bounds (``tuning_search.BOUNDS``,
log-uniform, seeded) and its cost is what ``tune_gains`` minimises: the worst share of the open
loop's error over the training cases (0.5, 1 and 4 Hz on Table 1's plant, 1 and 4 Hz on the
weak plant, in lockstep and replaying both measured latency profiles, three draws each: 35 closed
loops, 66,535 samples). Times, in one run:

- one at a time: each candidate's 35 loops through ``closed_loop.simulate``
  (``tuning_cost.case_score``, what ``tune_gains`` ran before);
- batched: a generation's candidates through ``tuning_cost.candidate_costs`` (the cases of one
  duration, every draw of them, one ``batch_loop.simulate_batch`` of every candidate);
- the same on ``--workers`` local processes (:class:`~dea_plant_sim.parallel.ChunkedMap`).

Prints evaluations per second, the ratios, and the largest relative difference between the two
paths' costs (and writes them to ``bench/results/``); asserts nothing about time.
"""

from __future__ import annotations

import argparse
import time

import numpy as np

from bench_results import Figure, Floor, write_results
from dea_controller.experiments.tuning_cases import training_cases
from dea_controller.experiments.tuning_cost import FAILED, candidate_costs, case_score
from dea_controller.experiments.tuning_search import BOUNDS
from dea_interfaces.blas_threads import limit_blas_threads
from dea_plant_sim.parallel import ChunkedMap


def candidates(kind: str, count: int, seed: int) -> list[dict[str, float]]:
    """Gain sets log-uniform within the search's bounds."""
    rng = np.random.default_rng(seed)
    return [
        {name: 10.0 ** rng.uniform(low, high) for name, (low, high) in BOUNDS[kind].items()}
        for _ in range(count)
    ]


def main() -> None:
    """Time the paths on the same candidates."""
    parser = argparse.ArgumentParser(description=__doc__)
    parser.add_argument("--kind", default="pbsmc", choices=sorted(BOUNDS))
    parser.add_argument("--batch", type=int, default=30, help="candidates batched (a generation)")
    parser.add_argument("--single", type=int, default=2, help="candidates scored one at a time")
    parser.add_argument("--workers", type=int, default=2, help="local processes")
    args = parser.parse_args()
    limit_blas_threads()
    cases = training_cases()
    drawn = candidates(args.kind, args.batch, seed=0)
    candidate_costs(drawn[:1], args.kind, cases[:1])  # the open loop's references, cached

    start = time.perf_counter()
    single = [
        min(max(case_score(args.kind, gains, case) for case in cases), FAILED)
        for gains in drawn[: args.single]
    ]
    single_rate = args.single / (time.perf_counter() - start)

    start = time.perf_counter()
    batched = candidate_costs(drawn, args.kind, cases)
    batched_rate = args.batch / (time.perf_counter() - start)

    with ChunkedMap(candidate_costs, (args.kind, cases), workers=args.workers) as pool:
        for _ in range(2):  # each process starts, imports, draws and loads the compiled step
            pool(drawn[:2])
        start = time.perf_counter()
        pooled = pool(drawn)
        pooled_rate = args.batch / (time.perf_counter() - start)

    difference = max(abs(b - s) / s for b, s in zip(batched, single, strict=False))
    loops = sum(len(c.seeds) for c in cases)
    print(
        f"{args.kind} gain-search candidates per second ({len(cases)} cases, {loops} loops each):"
    )
    print(f"  one at a time (simulate):          {single_rate:8.3f}")
    print(
        f"  batched, {args.batch} candidates:           {batched_rate:8.3f}  "
        f"({batched_rate / single_rate:.1f}x one at a time)"
    )
    print(
        f"  batched on {args.workers} local processes:     {pooled_rate:8.3f}  "
        f"({pooled_rate / batched_rate:.2f}x one process, "
        f"{pooled_rate / single_rate:.1f}x one at a time)"
    )
    print(
        f"  largest relative difference of a cost, batched against one at a time: "
        f"{difference:.1e}; the same on processes: {np.array_equal(pooled, batched)}"
    )
    alone = Floor("one at a time (simulate): candidates/s", single_rate, "1/s")
    write_results(
        "tuning_bench",
        [
            Figure(f"{args.kind}, batched, {args.batch}: candidates/s", batched_rate, "1/s", alone),
            Figure(
                f"{args.kind}, batched on {args.workers} processes: candidates/s",
                pooled_rate,
                "1/s",
                alone,
            ),
            Figure("largest relative difference of a cost", float(difference), "1"),
        ],
        details={
            "cases": len(cases),
            "loops": loops,
            "same_on_processes": bool(np.array_equal(pooled, batched)),
        },
        note="The floor is the one-at-a-time path, timed in the same run.",
    )


if __name__ == "__main__":
    main()
