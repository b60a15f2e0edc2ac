"""Benchmark: e_m / e_rms from a bag of 1 million displacement samples (1 kHz for 1000 s).

Writes a synthetic bag (a 1 Hz sine reference at 100 Hz, a displacement lagging it by 1 ms at
1 kHz) with the project's bag writer, then times
:func:`dea_controller.analysis.bag_metrics.bag_metrics` on it, and, as the baseline measured
in the same run, rosbags' own reading of the same messages without decoding. Prints the
figures (and writes them to ``bench/results/``); asserts nothing about time.
"""

from __future__ import annotations

import argparse
import tempfile
import time
from pathlib import Path

import numpy as np
from rosbags.highlevel import AnyReader

from bench_results import Figure, Floor, write_results
from dea_controller.analysis.bag_metrics import DISPLACEMENT, bag_metrics
from loop_bags import write_loop_bag


def main() -> None:
    """Write the bag, time the metrics and the bare read."""
    parser = argparse.ArgumentParser(description=__doc__)
    parser.add_argument("--samples", type=int, default=1_000_000, help="displacement samples")
    args = parser.parse_args()
    n = args.samples
    t_ns = np.arange(n, dtype=np.int64) * 1_000_000
    t_ref = np.arange(0, n // 10 + 1, dtype=np.int64) * 10_000_000
    omega = 2 * np.pi
    with tempfile.TemporaryDirectory() as tmp:
        bag = Path(tmp, "bench_bag")
        start = time.perf_counter()
        write_loop_bag(
            bag,
            displacement=(t_ns, 1.5e-4 + 1e-4 * np.sin(omega * (t_ns * 1e-9 - 1e-3))),
            reference=(
                t_ref,
                1.5e-4 + 1e-4 * np.sin(omega * t_ref * 1e-9),
                1e-4 * omega * np.cos(omega * t_ref * 1e-9),
            ),
        )
        written = time.perf_counter() - start
        size = sum(f.stat().st_size for f in bag.iterdir()) / 1e6
        print(
            f"wrote {n} displacement + {t_ref.size} reference samples in {written:.1f} s, "
            f"{size:.1f} MB"
        )
        start = time.perf_counter()
        with AnyReader([bag]) as reader:
            connections = [c for c in reader.connections if c.topic == DISPLACEMENT]
            count = sum(1 for _ in reader.messages(connections=connections))
        bare = time.perf_counter() - start
        start = time.perf_counter()
        result = bag_metrics(bag, period=1.0)
        elapsed = time.perf_counter() - start
        print(f"rosbags reading the {count} displacement messages, undecoded: {bare:.2f} s")
        print(
            f"bag_metrics: {elapsed:.2f} s for {result.samples} samples in the window "
            f"(e_m {result.e_m:.3f} %, e_rms {result.e_rms:.3f} %); "
            f"{n / elapsed / 1e3:.0f} k samples/s; {elapsed / bare:.2f} x the bare read"
        )
    bare_read = Floor(f"rosbags reading the {count} messages, undecoded", bare, "s")
    write_results(
        "bag_metrics_bench",
        [
            Figure(f"bag_metrics over {n} samples", elapsed, "s", bare_read),
            Figure("bag_metrics samples per second", n / elapsed, "1/s"),
            Figure("bag_metrics against the bare read", elapsed / bare, "1"),
            Figure(f"writing the bag ({size:.1f} MB)", written, "s"),
            Figure("e_m of the synthetic run", result.e_m, "%"),
            Figure("e_rms of the synthetic run", result.e_rms, "%"),
        ],
        details={"samples": n, "window_samples": result.samples, "bag_mb": size},
        note="The floor is rosbags' own read of the same messages, in the same run.",
    )


if __name__ == "__main__":
    main()
