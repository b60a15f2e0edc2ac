"""Benchmark: one plant step with OpenBLAS's default threads against one BLAS thread.

Each variant runs in a process of its own (the thread pools are per process), without the
user's OPENBLAS_NUM_THREADS or OMP_NUM_THREADS, one after the other in the same run: 1 kHz
steps of the plant under 2 kV (eq. 15, Table 1), and prints the median and p99 time per step
and their ratio. Why the node runtime calls ``dea_interfaces.blas_threads.limit_blas_threads``.

Usage (after ``source env.sh``): ``python bench/blas_threads_bench.py [--steps 5000]``.
A benchmark, not a test: it prints figures (and writes them to ``bench/results/``) and never
fails on them.
"""

from __future__ import annotations

import argparse
import json
import os
import subprocess
import sys
import time

import numpy as np

from bench_results import Figure, Floor, write_results
from dea_interfaces.blas_threads import USER_SETTINGS, limit_blas_threads
from dea_plant_sim.plant import DeaPlant


def time_steps(steps: int) -> list[float]:
    """Seconds per plant.step, for ``steps`` 1 ms steps under 2 kV."""
    plant = DeaPlant()
    times = []
    for _ in range(steps):
        started = time.perf_counter()
        plant.step(2000.0, 1e-3)
        times.append(time.perf_counter() - started)
    return times


def child(limited: bool, steps: int) -> None:
    """One variant, in this process: its step times as JSON on stdout."""
    if limited:
        limit_blas_threads()
    print(json.dumps(time_steps(steps)))


def run(limited: bool, steps: int) -> np.ndarray:
    """The step times of one variant, from a process of its own."""
    env = {k: v for k, v in os.environ.items() if k not in USER_SETTINGS}
    out = subprocess.run(
        [sys.executable, __file__, "--child", "limited" if limited else "default", str(steps)],
        env=env,
        check=True,
        capture_output=True,
        text=True,
    ).stdout
    return np.asarray(json.loads(out), dtype=np.float64)


def main() -> int:
    """Both variants, then the figures."""
    if len(sys.argv) == 4 and sys.argv[1] == "--child":
        child(sys.argv[2] == "limited", int(sys.argv[3]))
        return 0
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--steps", type=int, default=5000)
    args = parser.parse_args()
    default = run(limited=False, steps=args.steps)
    limited = run(limited=True, steps=args.steps)
    for label, times in (("default threads", default), ("one BLAS thread", limited)):
        print(
            f"plant step, {label}: median {np.median(times) * 1e3:.3f} ms, "
            f"p99 {np.percentile(times, 99) * 1e3:.3f} ms ({args.steps} steps)"
        )
    print(
        f"ratio default / one thread: median {np.median(default) / np.median(limited):.2f}, "
        f"p99 {np.percentile(default, 99) / np.percentile(limited, 99):.2f}"
    )
    figures = []
    for stat, of in (("median", np.median), ("p99", lambda a: np.percentile(a, 99))):
        figures.append(
            Figure(
                f"plant step, one BLAS thread: {stat}",
                float(of(limited)),
                "s",
                Floor(f"plant step, default threads: {stat}", float(of(default)), "s"),
            )
        )
    write_results(
        "blas_threads_bench",
        figures,
        details={"steps": args.steps},
        note="The floor is the same steps with OpenBLAS's default threads, in the same run.",
    )
    return 0


if __name__ == "__main__":
    sys.exit(main())
