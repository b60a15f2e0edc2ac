"""The sweep runner end to end: its command line, its summary, and runs that go wrong."""

from __future__ import annotations

import json
import os
import signal
import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest
from ament_index_python.packages import get_package_share_directory

from dea_controller.analysis.bag_metrics import bag_metrics
from dea_controller.analysis.metrics_cli import metrics_main
from dea_controller.experiments.processes import find_executable
from dea_controller.experiments.regimes import ControllerConfig, measure, scenarios
from dea_controller.experiments.run_monitor import RunMonitor
from dea_controller.experiments.sweep_plan import KEPT_TIME, RunSpec, plan
from dea_controller.experiments.sweep_run import Run, RunFailedError, SweepOptions
from dea_controller.experiments.sweep_schedule import domain_for, run_sweep
from dea_controller.laws.catalogue import PID
from dea_controller.recording.bag_reader import node_parameters, read_bag
from dea_interfaces.msg import ControllerState
from dea_plant_sim.model import DeaModelParams

from .harness import new_domain_id, sweep_cli


def processes_on_domains(domains: set[int]) -> list[int]:
    """Pids of live processes whose environment puts them on one of ``domains``."""
    found = []
    for entry in Path("/proc").iterdir():
        if not entry.name.isdigit() or int(entry.name) == os.getpid():
            continue
        try:
            environ = (entry / "environ").read_bytes().split(b"\0")
        except OSError:
            continue
        if any(f"ROS_DOMAIN_ID={d}".encode() in environ for d in domains):
            found.append(int(entry.name))
    return found


@pytest.mark.compat
@pytest.mark.lockstep
def test_short_sweep_from_the_command_line(
    tmp_path: Path, capsys: pytest.CaptureFixture[str]
) -> None:
    """``sweep`` for two controllers at 4 Hz with a parameter file: table, summaries, bags.

    The parameter file reaches the nodes it names (the plant's sensor noise and PBSMC's kp are
    in their recorded parameters), and ``metrics`` on the sweep's folder, through its command
    line and folder expansion, gives the numbers of summary.json.
    """
    params = tmp_path / "params.yaml"
    params.write_text(
        "plant_sim:\n  ros__parameters:\n    sensor_noise_std: 2.0e-7\n"
        "pbsmc_controller:\n  ros__parameters:\n    kp: 70.0\n"
    )
    out = tmp_path / "sweep"
    domain = new_domain_id()
    done = sweep_cli(
        *("--controllers", "none", "pbsmc", "--frequencies", "4", "--output", str(out)),
        *("--params-file", str(params)),
        domain_base=domain,
    )
    assert done.returncode == 0, done.stdout + done.stderr
    assert "| PBSMC (ours) |" in done.stdout
    assert "| PBSMC (paper) | 8.72 / 3.88 |" in done.stdout
    summary = json.loads((out / "summary.json").read_text())
    assert (out / "summary.md").read_text().startswith("# Table 3 in simulation")
    # the report: the figures of these runs (open loop and PBSMC at 4 Hz) and report.md
    assert "](fig7_tracking.png)" in (out / "report.md").read_text()
    for figure in ("fig7_tracking.png", "fig8_error.png", "fig9_loops.png", "fig3b_open_loop.png"):
        assert (out / figure).stat().st_size > 10_000
    runs = {r["controller"]: r for r in summary["runs"]}
    assert set(runs) == {"open_loop", "pbsmc"}  # "none": the alias
    for run in runs.values():
        assert run["error"] is None
        assert run["published"] == run["written"]
        bag = Path(run["bag"])
        params_seen = node_parameters(read_bag(bag, {}))
        assert params_seen["plant_sim"]["sensor_noise_std"] == 2.0e-7
    assert (
        node_parameters(read_bag(Path(runs["pbsmc"]["bag"]), {}))["pbsmc_controller"]["kp"] == 70.0
    )
    assert runs["pbsmc"]["e_rms"] < runs["open_loop"]["e_rms"]
    capsys.readouterr()
    assert metrics_main([str(out), "--json"]) == 0
    measured = {Path(m["bag"]).name: m for m in json.loads(capsys.readouterr().out)}
    for run in runs.values():
        assert measured[Path(run["bag"]).name]["e_m"] == run["e_m"]
    assert not processes_on_domains({domain_for(domain, 0), domain_for(domain, 1)})


def test_a_node_that_refuses_to_start_fails_its_run_and_the_sweep_goes_on(
    tmp_path: Path,
) -> None:
    """A bad PBSMC gain in the parameter file: that run names pbsmc_controller and its reason,
    the open-loop run after it completes, and no process of either run is left."""
    params = tmp_path / "params.yaml"
    params.write_text("pbsmc_controller:\n  ros__parameters:\n    kp: -1.0\n")
    domain = new_domain_id()
    runs = [RunSpec("pbsmc", "sine", 4.0**-1, 2.25), RunSpec("open_loop", "sine", 0.25, 2.25)]
    results = run_sweep(
        runs,
        tmp_path / "sweep",
        SweepOptions(params_file=params),
        domain_base=domain,
        out=open(os.devnull, "w"),  # noqa: SIM115 (closed with the test process)
    )
    assert results[0].error is not None
    assert "pbsmc_controller refused to start" in results[0].error
    assert "pbsmc_controller: kp must be > 0 N/m, got -1.0" in results[0].error
    assert results[0].e_m is None
    assert results[1].error is None
    assert results[1].e_m is not None
    assert not processes_on_domains({domain_for(domain, 0), domain_for(domain, 1)})


def test_a_controller_that_stops_publishing_is_named(tmp_path: Path) -> None:
    """SIGSTOP the controller mid-run: the run ends with an error naming it as stalled, and
    stop_all leaves no process of the run."""
    spec = RunSpec("pid", "sine", 1.0, 6.0)
    domain = new_domain_id()
    stopped: list[int] = []

    def freeze_controller(fraction: float) -> None:
        if fraction >= 0.3 and not stopped:
            pid = run.nodes["pid_controller"].pid
            os.kill(pid, signal.SIGSTOP)
            stopped.append(pid)

    options = SweepOptions(stall_timeout=3.0)
    run = Run(spec, tmp_path / "bag", tmp_path, domain, options, {}, freeze_controller)
    monitor = RunMonitor(domain)
    try:
        with pytest.raises(RunFailedError, match="pid_controller stopped publishing"):
            run.execute(monitor)
    finally:
        for pid in stopped:
            os.kill(pid, signal.SIGCONT)
        run.stop_all()
        monitor.close()
    assert all(node.returncode is not None for node in run.nodes.values())


def test_realtime_sweep_run(tmp_path: Path, report: list[str]) -> None:
    """``--realtime``: the same nodes on the wall clock give a bag that is measured."""
    runs = [RunSpec("pbsmc", "sine", 1.0, 3.0)]
    (result,) = run_sweep(
        runs,
        tmp_path,
        SweepOptions(mode="realtime"),
        domain_base=new_domain_id(),
        out=sys.stdout,
    )
    assert result.error is None, result.error
    assert result.e_m is not None
    assert result.samples > 0
    assert result.published == result.written
    report.append(
        f"sweep --realtime, pbsmc 1 Hz: e_m {result.e_m:.2f} %, e_rms {result.e_rms:.2f} %, "
        f"{result.samples} samples; published {result.published}, written {result.written}"
    )


def test_a_repeated_realtime_sweep_is_summarised_against_its_lockstep_run(
    tmp_path: Path, report: list[str]
) -> None:
    """``--realtime --repeat 2``: the run once in lockstep (in lockstep/), then twice on the
    wall clock (bags named for their repetition); summary.json gives the median and worst
    against the lockstep figure, which is that bag's own metrics, and every run its ringing
    score, as ``metrics --ringing`` computes it from the bag."""
    out = tmp_path / "sweep"
    done = sweep_cli(
        *("--realtime", "--repeat", "2", "--controllers", "pbsmc", "--frequencies", "4"),
        *("--duration", "1", "--output", str(out)),  # three periods measured
    )
    summary = json.loads((out / "summary.json").read_text())
    lockstep = summary["lockstep_runs"]
    assert [Path(r["bag"]).name for r in lockstep] == ["pbsmc_sine_4hz"], done.stdout
    assert Path(lockstep[0]["bag"]).parent == out / "lockstep"
    assert [Path(r["bag"]).name for r in summary["runs"]] == [
        "pbsmc_sine_4hz_rep01",
        "pbsmc_sine_4hz_rep02",
    ]
    (row,) = summary["repetitions"]
    finished = [r for r in summary["runs"] if r["error"] is None]
    assert row["runs"] == len(finished)
    assert row["failed"] == 2 - len(finished)
    assert finished, done.stdout + done.stderr  # a wall-clock run may fail, not both
    assert row["worst_e_m"] == max(r["e_m"] for r in finished)
    assert row["lockstep_e_m"] == lockstep[0]["e_m"]
    assert row["rang"] == sum(1 for r in finished if r["rings"])
    # each wall-clock run's on-time share is its plant's own count; lockstep has none
    for run in summary["runs"]:
        stats = out / "logs" / f"{Path(run['bag']).name}_plant_stats.json"
        share = json.loads(stats.read_text())["within_period"] if stats.exists() else None
        assert run["on_time"] == share
    assert lockstep[0]["on_time"] is None
    assert row["worst_on_time"] == min(r["on_time"] for r in finished)
    assert row["kept"] == sum(1 for r in finished if r["on_time"] >= KEPT_TIME)
    assert "repeated" in (out / "summary.md").read_text()
    for run in [*lockstep, *finished]:
        measured = bag_metrics(Path(run["bag"]), with_ringing=True)
        assert measured.e_m == run["e_m"]
        assert measured.ringing is not None
        assert measured.ringing.score == run["ringing"]
    report.append(
        f"sweep --realtime --repeat 2, pbsmc 4 Hz: worst {row['worst_e_m']:.2f} / "
        f"{row['worst_e_rms']:.2f} % against lockstep {row['lockstep_e_m']:.2f} / "
        f"{row['lockstep_e_rms']:.2f} %, ringing up to {row['worst_ringing']:.2f} %, "
        f"{row['rang']} of {row['runs']} rang, on time down to {row['worst_on_time']:.1%}, "
        f"{row['kept']} kept time"
    )


@pytest.mark.no_loop
def test_repeating_lockstep_runs_is_refused() -> None:
    """Lockstep is deterministic: ``--repeat`` without the wall clock is refused with why."""
    done = sweep_cli("--repeat", "3", "--frequencies", "4", "--output", "/nonexistent/sweep")
    assert done.returncode == 2
    assert "--repeat is for the wall clock" in done.stderr


@pytest.mark.parametrize("jobs", [1, 2])
def test_ctrl_c_stops_the_sweep_with_the_runs_under_way(tmp_path: Path, jobs: int) -> None:
    """SIGINT to the sweep alone (as a supervisor sends it) while its first run records: the
    sweep exits with 130 and says so (not a traceback), the run after the ``jobs`` under way
    never starts, and no node of any run is left."""
    out = tmp_path / "sweep"
    base = new_domain_id()
    controllers = ["pbsmc", "pid", "open_loop"][: jobs + 1]
    sweep = subprocess.Popen(
        [
            str(find_executable("dea_controller", "sweep")),
            *("--controllers", *controllers, "--frequencies", "0.1", "--jobs", str(jobs)),
            *("--output", str(out), "--domain-base", str(base)),
        ],
        stdout=subprocess.PIPE,
        stderr=subprocess.PIPE,
        text=True,
    )
    monitor = RunMonitor(domain_for(base, 0))
    try:
        recording = monitor.wait_for_status(
            lambda s: s.messages.get("/dea/displacement", 0) > 100, timeout=120
        )
        assert recording is not None, "the first run never recorded"
        sweep.send_signal(signal.SIGINT)
        _, stderr = sweep.communicate(timeout=60)
    finally:
        monitor.close()
        if sweep.poll() is None:
            sweep.kill()
    assert sweep.returncode == 130, stderr
    assert "interrupted" in stderr
    assert not (out / f"{controllers[-1]}_sine_0.1hz").exists()
    assert not processes_on_domains({domain_for(base, i) for i in range(len(controllers))})


@pytest.mark.lockstep
def test_runs_at_once_and_composed_runs_give_the_data_of_runs_one_at_a_time(
    tmp_path: Path,
) -> None:
    """``--jobs 2`` (two runs at once, each on its own domain) and ``--compose`` (each run's
    generator, controller and plant in one process) against ``--jobs 1``: every sample,
    command and reference of every bag equal bit for bit, the same nodes with the same
    parameters in the bags, and the same table."""
    # 1 s at 4 Hz (three periods measured): bit for bit holds over any length
    args = ("--controllers", "pid", "pbsmc", "--frequencies", "4", "--duration", "1")
    layouts = {"one at a time": ("--jobs", "1"), "at once": ("--jobs", "2")}
    layouts["composed"] = ("--jobs", "1", "--compose")
    done = {
        name: sweep_cli(*args, *extra, "--output", str(tmp_path / name.replace(" ", "_")))
        for name, extra in layouts.items()
    }
    for result in done.values():
        assert result.returncode == 0, result.stdout + result.stderr
        # one monitor per run, two at once: rcl warns of a second rosout publisher of one name
        assert "already registered" not in result.stdout + result.stderr
    assert "2 at once" in done["at once"].stdout
    summaries = {
        name: json.loads((tmp_path / name.replace(" ", "_") / "summary.json").read_text())
        for name in done
    }
    wanted = {
        "/dea/displacement": ["header.stamp.sec", "header.stamp.nanosec", "position"],
        "/dea/voltage_command": ["header.stamp.sec", "header.stamp.nanosec", "voltage"],
        "/dea/reference": ["header.stamp.sec", "header.stamp.nanosec", "position"],
    }
    # where the layouts' parameters differ: the files' folders
    differ = {"stats_file"}
    for layout in ("at once", "composed"):
        for one, other in zip(
            summaries["one at a time"]["runs"], summaries[layout]["runs"], strict=True
        ):
            assert one["controller"] == other["controller"]
            assert (one["e_m"], one["e_rms"]) == (other["e_m"], other["e_rms"])
            a, b = (read_bag(Path(run["bag"]), wanted) for run in (one, other))
            assert set(a.fields) == set(b.fields) == set(wanted)
            for topic, names in wanted.items():
                # as sets: a lockstep sample re-sent while its answer was late is the same.
                # Up to the run's end: past it, the reference's lookahead depends on when its
                # generator was stopped (a composed one goes with its plant)
                rows = [
                    sorted(
                        row
                        for row in set(zip(*(f[topic][n].tolist() for n in names), strict=True))
                        if row[0] * 10**9 + row[1] <= 10**9  # the run's 1 s
                    )
                    for f in (a.fields, b.fields)
                ]
                assert rows[0] == rows[1], (layout, topic)
                assert len(rows[0]) > 100, topic
            ours, theirs = node_parameters(a), node_parameters(b)
            loop = {"reference_generator", f"{one['controller']}_controller", "plant_sim"}
            assert set(ours) == set(theirs) == loop
            for node, values in ours.items():
                assert set(values) == set(theirs[node]), node
                assert {k: v for k, v in values.items() if k not in differ} == {
                    k: v for k, v in theirs[node].items() if k not in differ
                }, node
        table = [
            line for line in done["one at a time"].stdout.splitlines() if line.startswith("| ")
        ]
        assert table
        assert table == [line for line in done[layout].stdout.splitlines() if line.startswith("| ")]


@pytest.mark.no_loop
def test_runs_at_once_on_the_wall_clock_are_refused() -> None:
    """``--jobs 2 --realtime`` is refused with why; so is ``--jobs 0``."""
    done = sweep_cli("--realtime", "--jobs", "2", "--output", "/nonexistent/sweep")
    assert done.returncode == 2
    assert "wall-clock runs go one at a time" in done.stderr
    done = sweep_cli("--jobs", "0", "--output", "/nonexistent/sweep")
    assert done.returncode == 2
    assert "--jobs must be >= 1" in done.stderr


@pytest.mark.no_loop
def test_a_composed_node_started_elsewhere_is_refused() -> None:
    """``--compose`` with ``--on`` a node the composed loop holds: refused with why."""
    done = sweep_cli(
        "--compose", "--on", "hardware_driver=ip netns exec rig", "--output", "/nonexistent/sweep"
    )
    assert done.returncode == 2
    assert "--on hardware_driver: with --compose it runs inside composed_loop" in done.stderr


@pytest.mark.lockstep
def test_the_recorded_saturating_step_and_e_stop_give_the_ros_free_regimes_figures(
    tmp_path: Path,
) -> None:
    """The regimes the sweep can record: the saturating step (dea_controller's
    saturating_step.yaml) with a PID without anti-windup, and the e-stop (dea_plant_sim's
    estop.yaml) with PBSMC, in lockstep. Each bag's overshoot and settling, or peak and recovery
    after the e-stop, are what the ROS-free regimes measure for the same law and events."""
    share = {p: Path(get_package_share_directory(p)) for p in ("dea_controller", "dea_plant_sim")}
    step_params = tmp_path / "step.yaml"
    step_params.write_text(
        (share["dea_controller"] / "config" / "saturating_step.yaml").read_text()
        + "pid_controller:\n  ros__parameters:\n    anti_windup: false\n"
    )
    out = sys.stdout
    (step,) = run_sweep(
        plan(["pid"], "step"),
        tmp_path / "step",
        SweepOptions(params_file=step_params),
        domain_base=new_domain_id(),
        out=out,
    )
    estop_params = tmp_path / "estop.yaml"
    estop_params.write_text(
        (share["dea_plant_sim"] / "config" / "estop.yaml").read_text()
        + "pid_controller:\n  ros__parameters:\n    anti_windup: false\n"
    )
    (estop,) = run_sweep(
        plan(["pid"], "sine", [1.0]),
        tmp_path / "estop",
        SweepOptions(params_file=estop_params),
        domain_base=new_domain_id(),
        out=out,
    )
    assert step.error is None, step.error
    assert estop.error is None, estop.error
    by_name = {s.name: s for s in scenarios(DeaModelParams())}
    pid_no_aw = ControllerConfig("PID, no anti-windup", PID, {"anti_windup": False})
    step_scenario = by_name["saturating step"]
    expected = measure(step_scenario, pid_no_aw, step_scenario.run(pid_no_aw))
    assert expected.overshoot is not None
    assert expected.overshoot > 1.0  # it does overshoot
    assert step.overshoot == pytest.approx(expected.overshoot, rel=1e-6)
    assert step.settling_time == pytest.approx(expected.settling_time, abs=1e-9)
    assert (step.e_m, step.e_rms) == pytest.approx((expected.e_m, expected.e_rms), rel=1e-6)
    estop_scenario = by_name["e-stop"]
    expected = measure(estop_scenario, pid_no_aw, estop_scenario.run(pid_no_aw))
    assert estop.peak_after == pytest.approx(expected.peak_after, rel=1e-6)
    assert estop.recovery_time == pytest.approx(expected.recovery_time, abs=1e-9)
    assert (estop.e_m, estop.e_rms) == pytest.approx((expected.e_m, expected.e_rms), rel=1e-6)
    unreported = by_name["e-stop, unreported"]
    wound_up = measure(unreported, pid_no_aw, unreported.run(pid_no_aw))
    assert (wound_up.recovery_time or 0.0) > 3 * (expected.recovery_time or 0.0)  # it tells
    # the samples of the stop's half second, and only those, are flagged and rested on
    bag = read_bag(
        Path(estop.bag),
        {
            "/dea/displacement": ["header.stamp.sec", "header.stamp.nanosec", "output_stopped"],
            "/dea/controller_state": ["header.stamp.sec", "header.stamp.nanosec", "input_status"],
        },
    )

    def stamps(topic: str) -> np.ndarray:
        f = bag.fields[topic]
        return f["header.stamp.sec"] * 1_000_000_000 + f["header.stamp.nanosec"]

    samples = stamps("/dea/displacement")[bag.fields["/dea/displacement"]["output_stopped"]]
    status = bag.fields["/dea/controller_state"]["input_status"].astype(int)
    rested = stamps("/dea/controller_state")[(status & ControllerState.OUTPUT_STOPPED) != 0]
    expected_stamps = np.arange(1250, 1750) * 1_000_000  # 1 kHz, [1.25, 1.75) s
    np.testing.assert_array_equal(np.sort(samples), expected_stamps)
    np.testing.assert_array_equal(np.sort(rested), expected_stamps)


@pytest.mark.lockstep
def test_a_monitored_lockstep_run_gives_live_the_figures_of_its_recording(tmp_path: Path) -> None:
    """``sweep --monitor``: the run's tracking_monitor, live on the loop's topics, ends with
    the e_m / e_rms that metrics computes from the run's bag, in which its messages are, all
    of them."""
    (result,) = run_sweep(
        [RunSpec("pid", "sine", 0.25, 2.25)],
        tmp_path,
        SweepOptions(monitor=True),
        domain_base=new_domain_id(),
        out=sys.stdout,
    )
    assert result.error is None, result.error
    assert result.live_e_m is not None
    assert result.live_e_rms is not None
    assert result.live_e_m == pytest.approx(result.e_m, rel=1e-9)
    assert result.live_e_rms == pytest.approx(result.e_rms, rel=1e-9)
    assert result.published == result.written
    assert (result.written or {}).get("/dea/tracking_errors") == 9  # 2.25 s of 0.25 s periods
