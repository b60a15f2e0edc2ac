"""What a sweep tells: a line per finished run, then summary.md, summary.json and the report.

The tables themselves are :mod:`~dea_controller.experiments.sweep_plan`'s; the figures and
``report.md`` are :mod:`dea_controller.analysis.report`'s.
"""

from __future__ import annotations

import json
import sys
from collections.abc import Sequence
from pathlib import Path
from typing import TextIO

from dea_controller.analysis.bag_metrics import response_notes
from dea_controller.analysis.report import write_report
from dea_controller.experiments.git_commit import git_commit
from dea_controller.experiments.sweep_plan import (
    RunResult,
    pbsmc_verdict,
    recorded,
    repetition_markdown,
    repetition_rows,
    summary_json,
    summary_markdown,
)
from dea_controller.experiments.sweep_run import SweepOptions
from dea_controller.recording.bag_reader import BagError


def report_run(label: str, result: RunResult, out: TextIO) -> None:
    """One line per finished run: its figures, or why it failed."""
    paper = result.spec.paper()
    if result.error:
        on_time = "" if result.on_time is None else f" ({result.on_time:.1%} on time)"
        out.write(f"{label}: FAILED after {result.wall_time:.1f} s{on_time}: {result.error}\n")
    else:
        ringing = "unscored" if result.ringing is None else f"{result.ringing:.2f} %"
        ringing += " (RINGS)" if result.rings else ""
        out.write(
            f"{label}: e_m {result.e_m:.2f} %, e_rms {result.e_rms:.2f} %"
            + (f" (paper {paper[0]:.2f} / {paper[1]:.2f})" if paper else "")
            + "".join(f", {note}" for note in response_notes(result))
            + (
                f", live {result.live_e_m:.2f} / {result.live_e_rms:.2f} (tracking_monitor)"
                if result.live_e_m is not None and result.live_e_rms is not None
                else ""
            )
            + f", ringing {ringing}, "
            + ("" if result.on_time is None else f"{result.on_time:.1%} on time, ")
            + f"{result.samples} samples, "
            + f"{result.wall_time:.1f} s; {recorded(result)}\n"
        )
    out.flush()


def write_summary(
    results: Sequence[RunResult],
    sweep_dir: Path,
    options: SweepOptions,
    waveform: str,
    elapsed: float,
    lockstep: Sequence[RunResult] = (),
) -> int:
    """summary.md, summary.json and the report; printed too. The exit status of the sweep.

    A sweep with repetitions is summarised by :func:`~.sweep_plan.repetition_markdown` against its
    ``lockstep`` runs, whose own Table 3 follows it.
    """
    where = "in simulation" if options.plant == "sim" else "on the hardware driver"
    title = f"Table 3 {where} ({options.mode}, {waveform})"
    repeated = any(r.spec.repetition for r in results)
    rows = repetition_rows(results, lockstep) if repeated else []
    if repeated:
        markdown = repetition_markdown(rows, f"{title}, repeated")
        if lockstep:
            markdown += "\n" + summary_markdown(
                lockstep, f"Table 3 in simulation (lockstep, {waveform})"
            )
    else:
        markdown = summary_markdown(results, title)
    verdict = pbsmc_verdict(lockstep if repeated else results)
    footer = (f"\n{verdict}\n" if verdict else "") + (
        f"\n{len(results)} runs in {elapsed:.0f} s; bags and node logs in {sweep_dir}; recompute "
        f"with `ros2 run dea_controller metrics {sweep_dir}`.\n"
    )
    (sweep_dir / "summary.md").write_text(markdown + footer, encoding="utf-8")
    info = {
        "mode": options.mode,
        "plant": options.plant,
        "waveform": waveform,
        "params_file": str(options.params_file) if options.params_file else None,
        "git_commit": git_commit(Path.cwd()),
        "wall_time": elapsed,
    }
    summary = summary_json(results, info)
    if repeated:
        summary["repetitions"] = [row.as_dict() for row in rows]
        summary["lockstep_runs"] = [r.as_dict() for r in lockstep]
    (sweep_dir / "summary.json").write_text(json.dumps(summary, indent=2) + "\n", encoding="utf-8")
    print()
    print(markdown + footer, end="")
    finished = [Path(r.bag) for r in results if r.error is None]
    if finished:
        try:
            report = write_report(finished, sweep_dir, title)
        except BagError as error:
            print(f"no report: {error}", file=sys.stderr)
            return 1
        print(f"figures and {report.name} (the paper's Figs. 3B, 7-10): {report}")
    return 1 if any(r.error for r in (*results, *lockstep)) else 0
