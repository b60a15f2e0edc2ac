"""``ros2 run dea_controller regimes``: the regimes where PBSMC and PID differ, table and figures.

Runs every scenario of :mod:`dea_controller.experiments.regimes` with PBSMC, PID with
anti-windup and PID without (at the nodes' defaults, or at the gains of ``--params-file``), and
the paper's gains at its 10 kHz sample time; prints the table and writes ``regimes.md`` and one
figure per scenario (reference and displacement, and the error, a line per law) to
``--output``. ROS-free: the loop is the nodes' answer path on the simulated plant.
"""

from __future__ import annotations

import argparse
from collections.abc import Sequence
from pathlib import Path

from dea_controller.analysis.report import MM, UM, figure_panels, save_figure
from dea_controller.experiments.regimes import (
    ControllerConfig,
    RegimeResult,
    Scenario,
    default_laws,
    paper_laws,
    paper_scenarios,
    regime_table,
    run_regimes,
    scenarios,
)
from dea_controller.experiments.tuning_cases import perturbed_plant
from dea_controller.laws.catalogue import CONTROLLER_EXECUTABLES
from dea_controller.loop.closed_loop import LoopRecord
from dea_controller.recording.parameter_files import read_parameters_file
from dea_interfaces.blas_threads import limit_blas_threads

COLOURS = ("tab:red", "tab:blue", "tab:cyan", "tab:green")


def figure(scenario: Scenario, runs: Sequence[tuple[RegimeResult, LoopRecord]], path: Path) -> Path:
    """Reference and displacement (top) and the error (bottom) of each law in ``scenario``."""
    fig, (top, bottom) = figure_panels(2, scenario.name)
    first = runs[0][1]
    top.plot(first.time, first.reference * MM, "k--", lw=1.0, label="reference")
    for colour, (result, record) in zip(COLOURS, runs, strict=False):
        label = f"{result.law} (e_m {result.e_m:.2f} %)"
        top.plot(record.time, record.measurement * MM, color=colour, lw=0.9, label=label)
        error = (record.reference - record.measurement) * UM
        bottom.plot(record.time, error, color=colour, lw=0.9, label=result.law)
    for ax, unit in ((top, "displacement (mm)"), (bottom, "error x_d - x (um)")):
        if (event := scenario.disturbances.event) is not None:
            ax.axvspan(*event, color="0.85", zorder=0)
        ax.set_xlabel("time (s)")
        ax.set_ylabel(unit)
        ax.grid(alpha=0.3)
    top.legend(fontsize=8, loc="upper right")
    return save_figure(fig, path)


def _file_name(name: str) -> str:
    return "regime_" + "".join(c if c.isalnum() else "_" for c in name).strip("_") + ".png"


def with_gains(laws: Sequence[ControllerConfig], params_file: Path) -> list[ControllerConfig]:
    """The laws with the gains a parameter file gives their node (``tune_gains`` writes one).

    Raises ValueError for a file that cannot be read or holds no controller's section.
    """
    given = read_parameters_file(params_file)
    if not any(CONTROLLER_EXECUTABLES[law.kind] in given for law in laws):
        msg = f"{params_file}: no section for {', '.join(sorted({law.kind for law in laws}))}"
        raise ValueError(msg)
    tuned = []
    for law in laws:
        values = given.get(CONTROLLER_EXECUTABLES[law.kind], {})
        # the law's own values (anti_windup off) over the file's
        tuned.append(ControllerConfig(law.label, law.kind, {**values, **law.values}))
    return tuned


def main(argv: Sequence[str] | None = None) -> int:
    """Entry point of ``regimes``."""
    parser = argparse.ArgumentParser(
        prog="regimes",
        description=(
            "PBSMC against PID (with and without anti-windup) where they differ: a saturating "
            "step, an e-stop, a push, sensor dropouts, a perturbed plant, the paper's gains at "
            "10 kHz (ROS-free, the nodes' loop on the simulated plant)."
        ),
    )
    parser.add_argument("--output", type=Path, default=Path("regimes"), help="folder to write")
    parser.add_argument(
        "--params-file",
        type=Path,
        default=None,
        help="controller parameter file whose gains replace the defaults (e.g. tune_gains')",
    )
    parser.add_argument(
        "--skip-paper", action="store_true", help="leave out the paper's gains at 10 kHz"
    )
    args = parser.parse_args(argv)
    limit_blas_threads()
    laws = list(default_laws())
    if args.params_file is not None:
        try:
            laws = with_gains(laws, args.params_file)
        except ValueError as error:
            parser.error(str(error))
    plan = [(s, laws) for s in scenarios(perturbed_plant())]
    if not args.skip_paper:
        plan += [(s, list(paper_laws())) for s in paper_scenarios()]
    args.output.mkdir(parents=True, exist_ok=True)
    results: list[RegimeResult] = []
    sections = []
    for scenario, scenario_laws in plan:
        runs = run_regimes([scenario], scenario_laws)
        results.extend(result for result, _ in runs)
        path = figure(scenario, runs, args.output / _file_name(scenario.name))
        sections.append(f"![{scenario.name}]({path.name})")
        print(
            f"regimes: {scenario.name}: "
            + "; ".join(f"{r.law} e_m {r.e_m:.2f} %" for r, _ in runs),
            flush=True,
        )
    table = regime_table(results)
    report = args.output / "regimes.md"
    report.write_text("# Regimes\n\n" + table + "\n" + "\n\n".join(sections) + "\n")
    print("\n" + table, end="")
    print(f"regimes: {report} and {len(sections)} figures")
    return 0
