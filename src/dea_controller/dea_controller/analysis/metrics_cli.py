"""``ros2 run dea_controller metrics BAG [BAG ...] [--json] [--period S] [--ringing]``: eq. 17.

Prints e_m and e_rms of each bag (a folder of bags, such as a sweep's, stands for every bag in
it). A bag that cannot be measured is named on stderr with the reason, no number is printed for
it, and the exit status is 1. A step's overshoot and settling, and the peak and recovery after
a recorded e-stop or push, follow on the bag's line. With ``--ringing`` each bag's voltage
commands are scored for ringing too (:mod:`dea_controller.analysis.ringing`). ROS-free.
"""

from __future__ import annotations

import argparse
import json
import sys
from collections.abc import Sequence
from pathlib import Path

from dea_controller.analysis.bag_metrics import BagMetrics, bag_metrics, response_notes
from dea_controller.analysis.ringing import RING_THRESHOLD
from dea_controller.recording.bag_reader import BagError, expand_bags


def format_table(rows: Sequence[BagMetrics]) -> str:
    """A plain-text table of the metrics, one line per bag."""
    header = (
        f"{'bag':<40} {'controller':<10} {'waveform':<8} {'f (Hz)':>7} {'e_m (%)':>8} "
        f"{'e_rms (%)':>9} {'samples':>8}  window (s)"
    )
    scored = any(m.ringing is not None or m.ringing_error for m in rows)
    if scored:
        header += "  ringing (%)"
    lines = [header, "-" * len(header)]
    for m in rows:
        line = (
            f"{Path(m.bag).name:<40} {m.controller:<10} {m.waveform:<8} {1.0 / m.period:7.3f} "
            f"{m.e_m:8.2f} {m.e_rms:9.2f} {m.samples:8d}  "
            f"{m.window_start:.3f}-{m.window_end:.3f}"
        )
        if m.ringing is not None:
            rings = f" RINGS at {m.ringing.at:.2f} s" if m.ringing.rings else ""
            line += f"  {m.ringing.score:11.2f}{rings}"
        elif m.ringing_error:
            line += f"  {'-':>11} ({m.ringing_error.rpartition(': no ringing score: ')[2]})"
        line += "".join(f"; {note}" for note in response_notes(m))
        lines.append(line)
    return "\n".join(lines)


def metrics_main(argv: Sequence[str] | None = None) -> int:
    """Entry point of ``metrics``."""
    parser = argparse.ArgumentParser(
        prog="metrics",
        description=(
            "e_m and e_rms (eq. 17 of the paper, % of the reference's range) of recorded runs: "
            "dea/displacement against dea/reference at the same stamps, over the whole "
            "periods after the first."
        ),
    )
    parser.add_argument("bags", nargs="+", type=Path, help="bag directories or folders of bags")
    parser.add_argument("--json", action="store_true", help="print JSON instead of a table")
    parser.add_argument(
        "--period", type=float, help="s; the reference's period (default: from the bag)"
    )
    parser.add_argument(
        "--skip", type=int, default=1, help="whole periods skipped at the start (default 1)"
    )
    parser.add_argument(
        "--ringing",
        action="store_true",
        help="also score the voltage commands for ringing (%% of their span; rings above "
        f"{RING_THRESHOLD:g})",
    )
    args = parser.parse_args(argv)
    rows: list[BagMetrics] = []
    failed = 0
    for bag in expand_bags(args.bags):
        try:
            rows.append(
                bag_metrics(bag, period=args.period, skip=args.skip, with_ringing=args.ringing)
            )
        except BagError as error:
            failed += 1
            print(f"metrics: refused: {error}", file=sys.stderr)
    if args.json:
        print(json.dumps([m.as_dict() for m in rows], indent=2))
    elif rows:
        print(format_table(rows))
    return 1 if failed else 0


if __name__ == "__main__":
    sys.exit(metrics_main())
