"""The loop composed in one process against the loop as three, both measured in this run.

Each case is a ``sweep`` run twice, alternating, with and without ``--compose`` (the recorder
beside the loop both times), and each composed figure is written beside the same figure of the
three-process layout, its floor:

- lockstep (PBSMC, 0.5 Hz, 6 s): steps per second (the plant's count), and the loop's CPU per
  step (the loop's processes' CPU time from their stats files, summed over processes);
- the wall clock at 1 kHz (PBSMC, 1 Hz, default scheduler): the share of samples answered
  within one period, and the loop's CPU in cores over the run;
- ``make run``'s sweep (12 lockstep runs, one per CPU at once): its wall time.

Writes ``bench/results/composition_bench.{json,md}``. Nothing here is a pass or a failure:
``test/system`` proves the composed loop gives the same bags; this is how much less of the
machine it takes.

Usage (after ``source env.sh``): ``python bench/composition_bench.py [--repeat 2]``.
"""

from __future__ import annotations

import argparse
import json
import subprocess
import sys
import tempfile
from pathlib import Path
from typing import Any

from bench_results import Figure, Floor, write_results
from dea_controller.experiments.processes import find_executable

LAYOUTS = {"separate": (), "composed": ("--compose",)}
LOOP_NODES = ("reference_generator", "pbsmc_controller", "plant")


def sweep(out: Path, *args: str) -> dict[str, Any]:
    """One sweep into ``out``; its summary.json."""
    subprocess.run(
        [str(find_executable("dea_controller", "sweep")), *args, "--output", str(out)],
        check=False,
        stdout=subprocess.DEVNULL,
    )
    summary: dict[str, Any] = json.loads((out / "summary.json").read_text())
    return summary


def loop_stats(out: Path, run: dict[str, Any]) -> tuple[dict[str, Any], float]:
    """The plant's stats of ``run``, and the CPU time (s) of the loop's processes."""
    name = Path(run["bag"]).name
    stats = {
        node: json.loads((out / "logs" / f"{name}_{node}_stats.json").read_text())
        for node in LOOP_NODES
    }
    cpu: dict[int, float] = {}  # per process: its last node's figure is its whole
    for node in stats.values():
        cpu[node["pid"]] = max(cpu.get(node["pid"], 0.0), node["process_cpu_time"])
    return stats["plant"], sum(cpu.values())


def measure(workdir: Path, repeat: int) -> dict[str, dict[str, list[float]]]:
    """Every figure of every layout, ``repeat`` times each, the layouts alternating."""
    figures: dict[str, dict[str, list[float]]] = {name: {} for name in LAYOUTS}

    def add(layout: str, name: str, value: float) -> None:
        figures[layout].setdefault(name, []).append(value)

    one_run = ("--controllers", "pbsmc", "--jobs", "1")
    for i in range(repeat):
        for layout, extra in LAYOUTS.items():
            out = workdir / f"lockstep_{layout}_{i}"
            (run,) = sweep(out, *one_run, "--frequencies", "0.5", *extra)["runs"]
            plant, cpu = loop_stats(out, run)
            add(layout, "lockstep steps/s", plant["sample_rate"])
            add(layout, "lockstep loop CPU per step", cpu / plant["samples"])
            out = workdir / f"realtime_{layout}_{i}"
            (run,) = sweep(out, *one_run, "--frequencies", "1", "--realtime", *extra)["runs"]
            plant, cpu = loop_stats(out, run)
            add(layout, "1 kHz on time", plant["within_period"])
            add(layout, "1 kHz loop CPU", cpu / (plant["samples"] * 1e-3))
            summary = sweep(workdir / f"make_run_{layout}_{i}", *extra)
            add(layout, "make run's sweep", summary["wall_time"])
    return figures


UNITS = {
    "lockstep steps/s": "steps/s",
    "lockstep loop CPU per step": "s",
    "1 kHz on time": "1",
    "1 kHz loop CPU": "cores",
    "make run's sweep": "s",
}


def main(argv: list[str] | None = None) -> int:
    """Measure both layouts; print and write the figures."""
    parser = argparse.ArgumentParser(description=__doc__.split("\n", 1)[0])
    parser.add_argument("--repeat", type=int, default=2, help="runs of each case per layout")
    args = parser.parse_args(argv)
    if args.repeat < 1:
        parser.error(f"--repeat must be >= 1, got {args.repeat}")
    with tempfile.TemporaryDirectory() as scratch:
        measured = measure(Path(scratch), args.repeat)
    figures = []
    for name, unit in UNITS.items():
        for i, (composed, separate) in enumerate(
            zip(measured["composed"][name], measured["separate"][name], strict=True)
        ):
            floor = Floor(f"separate processes, {name}", separate, unit)
            figures.append(Figure(f"composed, {name} (pair {i + 1})", composed, unit, floor))
            print(f"{name} (pair {i + 1}): composed {composed:.4g}, separate {separate:.4g} {unit}")
    write_results(
        "composition_bench",
        figures,
        details=measured,
        note="Each composed figure beside the same figure of the three-process layout, "
        "measured alternately in the same run (the recorder running in both).",
    )
    return 0


if __name__ == "__main__":
    sys.exit(main())
