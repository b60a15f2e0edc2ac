"""The paper's figures from recorded runs, and a ``report.md`` that shows them (ROS-free).

``ros2 run dea_controller report BAG_OR_SWEEP... [--output DIR]`` reads each bag as
:func:`~dea_controller.analysis.bag_metrics.run_series` aligns it (the measured displacement against
the reference the controller tracked, eq. (17)'s window) and writes PNG figures with
matplotlib's object API (no pyplot state, no display needed):

- ``fig7_tracking.png``: reference and displacement against time, a panel per sine frequency,
  a colour per controller (the paper's Fig. 7);
- ``fig8_error.png``: the tracking error x_d - x against time, the same panels (Fig. 8);
- ``fig9_loops.png``: displacement against reference, a panel per frequency (Fig. 9);
- ``fig3b_open_loop.png``: displacement against voltage of the open-loop runs, a colour per
  frequency (Fig. 3B, the rate-dependent hysteresis);
- ``fig10_triangle.png``: the triangle runs against time (Fig. 10).

A figure with no run to show is not written, and ``report.md`` says so. Time axes start at the
first whole period eq. (17) measures, so every panel shows what the numbers are taken over.
Units: mm, um, kV and s on the axes; SI inside.
"""

from __future__ import annotations

import argparse
import functools
import sys
from collections.abc import Callable, Sequence
from dataclasses import dataclass
from pathlib import Path

import numpy as np
from matplotlib import colormaps
from matplotlib.axes import Axes
from matplotlib.figure import Figure

from dea_controller.analysis.bag_metrics import RunSeries, run_errors, run_series
from dea_controller.analysis.paper import paper_errors
from dea_controller.laws.catalogue import CONTROLLER_LABELS, CONTROLLERS, OPEN_LOOP
from dea_controller.recording.bag_reader import BagError, expand_bags

CONTROLLER_ORDER = (*CONTROLLERS, "unknown")
LABELS = {**CONTROLLER_LABELS, "unknown": "unknown"}
COLOURS = {OPEN_LOOP: "tab:gray", "pid": "tab:blue", "pbsmc": "tab:red", "unknown": "tab:green"}
MM, UM, KV = 1e3, 1e6, 1e-3  # SI -> axis units


@dataclass(frozen=True)
class ReportRun:
    """One bag in the report: its aligned series and its eq. (17) errors."""

    series: RunSeries
    e_m: float  # %
    e_rms: float  # %

    @property
    def name(self) -> str:
        """The bag's folder name."""
        return Path(self.series.bag).name


def load(bags: Sequence[Path]) -> tuple[list[ReportRun], list[str]]:
    """The runs that can be shown, and one line per bag that cannot (with the reason)."""
    runs: list[ReportRun] = []
    refused: list[str] = []
    for bag in bags:
        try:
            series = run_series(bag, with_voltage=True)
        except BagError as error:
            refused.append(f"{bag}: {error}")
            continue
        try:
            e_m, e_rms, _ = run_errors(series)
        except BagError as error:
            refused.append(str(error))
            continue
        runs.append(ReportRun(series, e_m, e_rms))
    return runs, refused


def _order(run: ReportRun) -> tuple[float, int]:
    controller = run.series.controller
    rank = CONTROLLER_ORDER.index(controller) if controller in CONTROLLER_ORDER else 99
    return run.series.frequency, rank


def _window(run: ReportRun) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """(t from the window's start, displacement, reference) over eq. (17)'s window."""
    s = run.series
    t = s.time[s.window]
    return t - t[0], s.displacement[s.window], s.reference[s.window]


def figure_panels(count: int, title: str) -> tuple[Figure, list[Axes]]:
    """A figure of ``count`` panels one above the other, with ``title``."""
    figure = Figure(figsize=(8.0, 2.6 * count + 0.6))
    axes = figure.subplots(count, 1, squeeze=False)
    figure.suptitle(title)
    return figure, list(axes[:, 0])


def _by_frequency(runs: Sequence[ReportRun]) -> dict[float, list[ReportRun]]:
    groups: dict[float, list[ReportRun]] = {}
    for run in sorted(runs, key=_order):
        groups.setdefault(round(run.series.frequency, 6), []).append(run)
    return groups


def _panel_title(series: RunSeries) -> str:
    if series.waveform == "step" and series.step is not None:
        return f"step of {series.step[1] * MM:.3g} mm at {series.step[0]:.3g} s"
    if series.waveform == "triangle":
        return f"triangle, period {series.period:.3g} s"
    return f"{series.frequency:.3g} Hz"


def save_figure(figure: Figure, path: Path) -> Path:
    """Lay ``figure`` out and write it to ``path`` (PNG); return the path."""
    figure.tight_layout()
    figure.savefig(path, dpi=110)
    return path


def figure_tracking(runs: Sequence[ReportRun], path: Path, *, error: bool = False) -> Path:
    """Fig. 7 (or with ``error``, Fig. 8): a panel per frequency, a line per controller."""
    groups = _by_frequency(runs)
    what = "Tracking error x_d - x" if error else "Reference and displacement"
    figure, axes = figure_panels(len(groups), f"{what} (eq. 17 window)")
    for ax, group in zip(axes, groups.values(), strict=True):
        reference_drawn = False
        for run in group:
            t, y, r = _window(run)
            c = run.series.controller
            label = f"{LABELS.get(c, c)} (e_m {run.e_m:.2f} %)"
            if error:
                ax.plot(t, (r - y) * UM, color=COLOURS.get(c, "k"), lw=0.9, label=label)
            else:
                if not reference_drawn:
                    ax.plot(t, r * MM, "k--", lw=1.0, label="reference")
                    reference_drawn = True
                ax.plot(t, y * MM, color=COLOURS.get(c, "k"), lw=0.9, label=label)
        ax.set_title(_panel_title(group[0].series))
        ax.set_xlabel("time in the window (s)")
        ax.set_ylabel("error (um)" if error else "displacement (mm)")
        ax.grid(alpha=0.3)
        ax.legend(fontsize=8, loc="upper right")
    return save_figure(figure, path)


def figure_loops(runs: Sequence[ReportRun], path: Path) -> Path:
    """Fig. 9: displacement against reference, a panel per frequency, a colour per controller."""
    groups = _by_frequency(runs)
    figure = Figure(figsize=(3.2 * len(groups) + 0.6, 3.6))
    axes = figure.subplots(1, len(groups), squeeze=False)
    figure.suptitle("Displacement against reference")
    for ax, group in zip(axes[0], groups.values(), strict=True):
        low, high = np.inf, -np.inf
        for run in group:
            _, y, r = _window(run)
            c = run.series.controller
            ax.plot(r * MM, y * MM, color=COLOURS.get(c, "k"), lw=0.9, label=LABELS.get(c, c))
            low, high = min(low, float(r.min())), max(high, float(r.max()))
        ax.plot([low * MM, high * MM], [low * MM, high * MM], "k:", lw=0.8, label="x = x_d")
        ax.set_title(_panel_title(group[0].series))
        ax.set_xlabel("reference (mm)")
        ax.set_ylabel("displacement (mm)")
        ax.grid(alpha=0.3)
        ax.legend(fontsize=7, loc="upper left")
    return save_figure(figure, path)


def figure_open_loop(runs: Sequence[ReportRun], path: Path) -> Path:
    """Fig. 3B: displacement against the voltage applied, one loop per frequency."""
    figure = Figure(figsize=(6.0, 4.5))
    ax = figure.subplots()
    colours = colormaps["viridis"]
    ordered = sorted(runs, key=_order)
    for i, run in enumerate(ordered):
        s = run.series
        assert s.voltage is not None
        w = s.window & np.isfinite(s.voltage)
        shade = colours(i / max(1, len(ordered) - 1))
        ax.plot(s.voltage[w] * KV, s.displacement[w] * MM, color=shade, lw=0.9)
        ax.plot([], [], color=shade, label=f"{s.frequency:g} Hz")
    ax.set_title("Open loop: displacement against voltage")
    ax.set_xlabel("voltage (kV)")
    ax.set_ylabel("displacement (mm)")
    ax.grid(alpha=0.3)
    ax.legend(fontsize=8)
    return save_figure(figure, path)


def _markdown_table(runs: Sequence[ReportRun]) -> str:
    lines = [
        "| run | controller | waveform | f (Hz) | e_m (%) | e_rms (%) | paper e_m / e_rms |",
        "|---|---|---|---|---|---|---|",
    ]
    for run in sorted(runs, key=lambda r: (r.series.waveform, *_order(r))):
        s = run.series
        paper = paper_errors(s.controller, s.waveform, s.frequency)
        cited = f"{paper[0]:.2f} / {paper[1]:.2f}" if paper else ""
        lines.append(
            f"| {run.name} | {LABELS.get(s.controller, s.controller)} | {s.waveform} | "
            f"{s.frequency:.4g} | {run.e_m:.2f} | {run.e_rms:.2f} | {cited} |"
        )
    return "\n".join(lines)


def write_report(bags: Sequence[Path], output: Path, title: str = "Report") -> Path:
    """Figures and ``report.md`` for ``bags`` in ``output``; the report's path.

    Raises :class:`~dea_controller.recording.bag_reader.BagError` if no bag can be shown.
    """
    runs, refused = load(bags)
    if not runs:
        msg = "no bag to report on:\n" + "\n".join(refused or ["(none given)"])
        raise BagError(msg)
    output.mkdir(parents=True, exist_ok=True)
    sines = [r for r in runs if r.series.waveform not in ("triangle", "step")]
    triangles = [r for r in runs if r.series.waveform == "triangle"]
    steps = [r for r in runs if r.series.waveform == "step"]
    open_loop = [
        r
        for r in sines
        if r.series.controller == OPEN_LOOP
        and r.series.voltage is not None
        and np.any(np.isfinite(r.series.voltage))
    ]
    sections = [
        f"# {title}",
        "",
        "e_m / e_rms of eq. (17), in % of the reference's range, over the whole periods after "
        "the first; the paper's figures are its Table 3 (sines).",
        "",
        _markdown_table(runs),
        "",
    ]
    draw_error: Callable[[Sequence[ReportRun], Path], Path] = functools.partial(
        figure_tracking, error=True
    )
    figures: list[tuple[str, str, list[ReportRun], Callable[[Sequence[ReportRun], Path], Path]]]
    figures = [
        ("Fig. 7: tracking", "fig7_tracking.png", sines, figure_tracking),
        ("Fig. 8: tracking error", "fig8_error.png", sines, draw_error),
        ("Fig. 9: displacement against reference", "fig9_loops.png", sines, figure_loops),
        ("Fig. 3B: open-loop hysteresis", "fig3b_open_loop.png", open_loop, figure_open_loop),
        ("Fig. 10: triangle references", "fig10_triangle.png", triangles, figure_tracking),
        ("Step responses", "step_response.png", steps, figure_tracking),
    ]
    for heading, name, subset, draw in figures:
        sections.append(f"## {heading}")
        sections.append("")
        if not subset:
            sections.append("No run of this kind in these bags.")
        else:
            draw(subset, output / name)
            sections.append(f"![{heading}]({name})")
        sections.append("")
    if refused:
        sections += ["## Bags left out", "", *(f"- {line}" for line in refused), ""]
    report = output / "report.md"
    report.write_text("\n".join(sections), encoding="utf-8")
    return report


def main(argv: Sequence[str] | None = None) -> int:
    """Entry point of ``report``."""
    parser = argparse.ArgumentParser(
        prog="report", description="The paper's figures and a report.md from recorded bags."
    )
    parser.add_argument("bags", nargs="+", type=Path, help="bags, or folders of bags (a sweep)")
    parser.add_argument(
        "--output",
        type=Path,
        help="where to write (default: the folder given, if one folder of bags; else ./report)",
    )
    args = parser.parse_args(argv)
    output = args.output
    if output is None:
        only = args.bags[0]
        one_folder = len(args.bags) == 1 and only.is_dir() and not (only / "metadata.yaml").exists()
        output = only if one_folder else Path("report")
    try:
        report = write_report(expand_bags(args.bags), output)
    except BagError as error:
        print(f"report: {error}", file=sys.stderr)
        return 1
    print(f"report: {report}")
    return 0


if __name__ == "__main__":
    sys.exit(main())
