"""``ros2 run dea_controller recover_bag BAG [--output OUT]``: finish a killed recorder's bag.

Rewrites what an unfinished bag (its recorder killed) holds as a finished bag, ``BAG_recovered``
by default. ROS-free.
"""

from __future__ import annotations

import argparse
import sys
from collections.abc import Sequence
from pathlib import Path

from dea_controller.recording.bag_reader import BagError, recover_bag


def recover_main(argv: Sequence[str] | None = None) -> int:
    """Entry point of ``recover_bag``."""
    parser = argparse.ArgumentParser(
        prog="recover_bag",
        description=(
            "Rewrite the readable part of an unfinished bag (recorder killed: no metadata.yaml, "
            "no MCAP summary) as a finished bag."
        ),
    )
    parser.add_argument("bag", type=Path, help="the unfinished bag directory")
    parser.add_argument("--output", type=Path, help="the new bag (default BAG_recovered)")
    args = parser.parse_args(argv)
    try:
        recovery = recover_bag(args.bag, args.output)
    except (BagError, OSError) as error:
        print(f"recover_bag: {error}", file=sys.stderr)
        return 1
    counts = ", ".join(f"{topic} {n}" for topic, n in recovery.counts.items())
    tail = "; the cut-off last chunk was dropped" if recovery.truncated else ""
    print(f"recovered {recovery.output}: {counts}{tail}")
    return 0


if __name__ == "__main__":
    sys.exit(recover_main())
