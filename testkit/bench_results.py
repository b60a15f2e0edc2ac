"""What a benchmark measured, written where the docs quote it from: ``bench/results/<name>``.

Every bench calls :func:`write_results` once with its figures. It writes

- ``<name>.json``: each figure with its unit and, beside it, the floor or baseline measured in
  the same run (the machine's bare timer, ``bench/timer_floor.py``, or the bench's own
  baseline: the one-at-a-time path, the bare read, the ping-pong), with the command line, the
  CPUs, the Python version and a timestamp (UTC);
- ``<name>.md``: the same figures as a short table a document can quote, under the command that
  made them and the machine's CPUs and Python (no date: a document quoting it stays undated).

A figure that is not a finite number (a ratio to a zero, a share of no trials) is written as
``null`` with the reason (the bench's, or "not a finite number: nan"): JSON has no NaN, and a
long run's other figures are not lost to one empty one. The same holds for the ``details``.
"""

from __future__ import annotations

import json
import math
import os
import platform
import re
import shlex
import subprocess
import sys
from collections.abc import Mapping, Sequence
from dataclasses import dataclass
from datetime import UTC, datetime
from pathlib import Path
from typing import Any

BENCH = Path(__file__).resolve().parents[1] / "bench"
RESULTS = BENCH / "results"
_NAME = re.compile(r"[a-z][a-z0-9_]*")


@dataclass(frozen=True)
class Floor:
    """The figure a measured one stands on: measured in the same run, in the same unit."""

    name: str
    value: float
    unit: str


@dataclass(frozen=True)
class Figure:
    """One measured figure: its value in ``unit``, and the floor it is read against."""

    name: str
    value: float
    unit: str  # SI, or "1" for a share or a ratio, or what is counted ("frames", "samples/s")
    floor: Floor | None = None
    why: str = ""  # why the value is not a finite number, when it is not


def _finite(value: float, why: str) -> tuple[float | None, str]:
    if isinstance(value, bool) or not isinstance(value, int | float):
        msg = f"a figure is a number, not {value!r}"
        raise TypeError(msg)
    if math.isfinite(value):
        return value, ""
    return None, why or f"not a finite number: {value!r}"


def _unit(unit: str, name: str) -> str:
    if not unit.strip():
        msg = f"figure {name!r} has no unit (a share or a ratio is '1')"
        raise ValueError(msg)
    return unit


def _figure_json(figure: Figure) -> dict[str, Any]:
    value, why = _finite(figure.value, figure.why)
    out: dict[str, Any] = {
        "name": figure.name,
        "value": value,
        "unit": _unit(figure.unit, figure.name),
    }
    if why:
        out["why"] = why
    if figure.floor is not None:
        floor_value, floor_why = _finite(figure.floor.value, "")
        out["floor"] = {
            "name": figure.floor.name,
            "value": floor_value,
            "unit": _unit(figure.floor.unit, figure.floor.name),
        }
        if floor_why:
            out["floor"]["why"] = floor_why
    else:
        out["floor"] = None
    return out


def _plain(value: object) -> object:
    """``value`` as JSON can hold it: non-finite floats as null, tuples as lists."""
    if isinstance(value, float) and not math.isfinite(value):
        return None
    if isinstance(value, Mapping):
        return {str(k): _plain(v) for k, v in value.items()}
    if isinstance(value, list | tuple):
        return [_plain(v) for v in value]
    return value


def _number(value: float | None, unit: str) -> str:
    if value is None:
        return "n/a"
    text = f"{value:.4g}" if isinstance(value, float) else str(value)
    return text if unit == "1" else f"{text} {unit}"


def _markdown(record: Mapping[str, Any], note: str) -> str:
    lines = [
        f"# {record['bench']}",
        "",
        f"`{record['command']}` on {record['cpus']} CPUs, Python {record['python']}",
        "",
        "| figure | value | floor (same run) |",
        "|---|---|---|",
    ]
    for f in record["figures"]:
        value = _number(f["value"], f["unit"])
        if "why" in f:
            value += f" ({f['why']})"
        floor = f["floor"]
        beside = (
            "" if floor is None else f"{floor['name']}: {_number(floor['value'], floor['unit'])}"
        )
        lines.append(f"| {f['name']} | {value} | {beside} |")
    if note:
        lines += ["", note]
    return "\n".join(lines) + "\n"


def command_line(argv: Sequence[str] | None = None) -> str:
    """How this bench was started, as a shell would be given it (``python bench/x.py ...``)."""
    script, *args = sys.argv if argv is None else argv
    return shlex.join(["python", os.path.relpath(script, BENCH.parent), *args])


def write_results(
    name: str,
    figures: Sequence[Figure],
    *,
    details: Mapping[str, object] | None = None,
    note: str = "",
    directory: Path = RESULTS,
    argv: Sequence[str] | None = None,
) -> tuple[Path, Path]:
    """Write ``<directory>/<name>.json`` and ``.md``; the two paths.

    They are printed on stderr: stdout is the bench's, which may be JSON for another program.
    ``details``: the bench's own record of the run (what it printed, in full), kept in the JSON
    only. ``note``: a sentence under the table (what the floor is, what a figure means).
    """
    if not _NAME.fullmatch(name):
        msg = f"a bench's name is snake_case, not {name!r}"
        raise ValueError(msg)
    if not figures:
        msg = f"{name}: no figures to write"
        raise ValueError(msg)
    record: dict[str, Any] = {
        "bench": name,
        "command": command_line(argv),
        "cpus": os.cpu_count(),
        "cpus_usable": len(os.sched_getaffinity(0)),
        "python": platform.python_version(),
        "timestamp": datetime.now(UTC).isoformat(timespec="seconds"),
        "figures": [_figure_json(f) for f in figures],
        "details": _plain(details or {}),
    }
    directory.mkdir(parents=True, exist_ok=True)
    json_path, md_path = directory / f"{name}.json", directory / f"{name}.md"
    json_path.write_text(json.dumps(record, indent=2, allow_nan=False) + "\n", encoding="utf-8")
    md_path.write_text(_markdown(record, note), encoding="utf-8")
    print(f"results: {json_path} and {md_path.name}", file=sys.stderr, flush=True)
    return json_path, md_path


def bare_timer(rate: float, seconds: float, priority: int = 0) -> dict[str, Any]:
    """The machine's own floor at ``rate`` (``bench/timer_floor.py``), or ``{"error": why}``.

    In a process of its own (it pins one process per CPU), measured when called: a machine's
    timekeeping changes from minute to minute, so a floor is measured just before its figure.
    """
    done = subprocess.run(
        [
            sys.executable,
            str(BENCH / "timer_floor.py"),
            *("--rate", str(rate), "--seconds", str(seconds)),
            *("--realtime-priority", str(priority), "--json"),
        ],
        capture_output=True,
        text=True,
        timeout=seconds + 60.0,
        check=False,
    )
    if done.returncode != 0:  # SCHED_FIFO refused, say
        lines = done.stderr.strip().splitlines() or [f"exit status {done.returncode}"]
        return {"error": lines[-1]}
    result: dict[str, Any] = json.loads(done.stdout.strip().splitlines()[-1])
    return result


def bare_timer_floor(timer: Mapping[str, Any], label: str) -> Floor | None:
    """The bare timer's worst-CPU share of wakes within one period, as a floor.

    None if it could not be measured (SCHED_FIFO refused): the reason is in ``timer``.
    """
    if "error" in timer:
        return None
    return Floor(f"bare timer {label}, worst CPU within one period", timer["within_period"], "1")
