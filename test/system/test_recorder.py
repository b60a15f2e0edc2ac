"""The recorder on a real loop: nothing dropped, the run described, kill -9, SIGTERM, full disk."""

from __future__ import annotations

import os
import resource
import signal
import subprocess
import sys
import time
from collections.abc import Iterator
from contextlib import contextmanager
from pathlib import Path

import pytest
import yaml
from diagnostic_msgs.msg import DiagnosticArray, DiagnosticStatus
from mcap.reader import make_reader
from mcap_ros2.decoder import DecoderFactory
from rosbags.highlevel import AnyReader

from dea_controller.analysis.bag_metrics import DISPLACEMENT
from dea_controller.analysis.metrics_cli import metrics_main
from dea_controller.experiments.processes import (
    FASTDDS_PROFILE_VARIABLE,
    NodeProcess,
    middleware_environment,
    ros_arguments,
)
from dea_controller.experiments.run_monitor import BackgroundNode, RunMonitor
from dea_controller.experiments.sweep_plan import RunSpec
from dea_controller.experiments.sweep_run import Run, RunFailedError, SweepOptions, node_stats
from dea_controller.experiments.sweep_schedule import run_sweep
from dea_controller.laws.pbsmc import DEFAULT_PBSMC_GAINS
from dea_controller.recording.bag_reader import (
    BagNotClosedError,
    check_bag,
    node_parameters,
    read_bag,
)
from dea_controller.recording.bag_writer import RESERVE_FILE
from dea_controller.recording.recorder_status import DIAGNOSTICS_TOPIC, MESSAGES_KEY, STATUS_NAME
from dea_controller.recording.recover_cli import recover_main
from dea_interfaces.contract import set_stamp
from dea_interfaces.msg import Displacement
from dea_interfaces.qos import LOOP_QOS

from .harness import env_for, new_domain_id
from .parameter_server import ParameterServer

pytestmark = pytest.mark.lockstep  # runs on the simulated clock only


def counts_by_reader(bag: Path) -> tuple[dict[str, int], dict[str, int]]:
    """Messages per topic as rosbags and as mcap (decoding with the bag's schemas) count them."""
    by_rosbags: dict[str, int] = {}
    with AnyReader([bag]) as reader:
        for connection, _, raw in reader.messages():
            reader.deserialize(raw, connection.msgtype)
            by_rosbags[connection.topic] = by_rosbags.get(connection.topic, 0) + 1
    by_mcap: dict[str, int] = {}
    with next(bag.glob("*.mcap")).open("rb") as stream:
        decoded = make_reader(stream, decoder_factories=[DecoderFactory()])
        for _, channel, _, _ in decoded.iter_decoded_messages():
            by_mcap[channel.topic] = by_mcap.get(channel.topic, 0) + 1
    return by_rosbags, by_mcap


@pytest.mark.parametrize("message_executor", ["events", "single_threaded"])
def test_every_published_message_is_in_the_bag_with_the_run_description(
    tmp_path: Path, report: list[str], message_executor: str
) -> None:
    """PBSMC at 1 Hz, 3 s lockstep: per topic, what the nodes published = what the bag holds,
    whichever executor takes the recorder's messages.

    Both readers count the same; the bag carries every node's parameters (not those of the
    recorder's hidden message node), the controller type and the git commit, and the QoS its
    publishers offer.
    """
    spec = RunSpec("pbsmc", "sine", 1.0, 3.0)
    params = tmp_path / "recorder.yaml"
    params.write_text(f"recorder:\n  ros__parameters:\n    message_executor: {message_executor}\n")
    options = SweepOptions(params_file=params)
    (result,) = run_sweep([spec], tmp_path / "sweep", options, domain_base=new_domain_id())
    assert result.error is None, result.error
    assert result.published is not None
    assert set(result.published) == {
        "/dea/displacement",
        "/dea/voltage_command",
        "/dea/controller_state",
        "/dea/reference",
    }
    assert result.published == result.written
    bag = Path(result.bag)
    by_rosbags, by_mcap = counts_by_reader(bag)
    assert by_rosbags == by_mcap == result.written
    assert result.published["/dea/displacement"] >= 3001
    contents = read_bag(bag, {})
    assert contents.custom_data["controller"] == "pbsmc"
    assert contents.custom_data["git_commit"] != ""
    params = node_parameters(contents)
    assert set(params) == {"plant_sim", "reference_generator", "pbsmc_controller"}
    assert params["plant_sim"]["mode"] == "lockstep"
    assert params["reference_generator"]["frequency"] == 1.0
    assert params["pbsmc_controller"]["kp"] == DEFAULT_PBSMC_GAINS.kp
    info = yaml.safe_load((bag / "metadata.yaml").read_text())["rosbag2_bagfile_information"]
    offered = {
        t["topic_metadata"]["name"]: t["topic_metadata"]["offered_qos_profiles"]
        for t in info["topics_with_message_count"]
    }
    assert offered["/dea/reference"][0]["durability"] == "transient_local"
    assert offered["/dea/displacement"][0]["depth"] == LOOP_QOS.depth
    log = (tmp_path / "sweep" / "logs" / f"{spec.name}_recorder.log").read_text()
    assert f"messages on {message_executor}" in log
    report.append(
        f"recorder ({message_executor}), lockstep 1 kHz: published = written = {result.written}; "
        f"run {result.wall_time:.1f} s"
    )


def test_kill_9_of_the_recorder_leaves_all_but_its_last_chunk(
    tmp_path: Path, report: list[str]
) -> None:
    """kill -9 mid-run: the run fails naming the recorder; the bag is refused with the way out;
    recover_bag brings back every sample from 0 s on, without a gap, to within 1 s of the last
    stamp the recorder reported before the kill."""
    spec = RunSpec("pbsmc", "sine", 1.0, 4.0)
    killed: dict[str, int] = {}
    monitor_box: list[RunMonitor] = []

    def kill_halfway(fraction: float) -> None:
        if fraction >= 0.5 and not killed:
            status = monitor_box[0].status
            killed["stamp"] = status.last_stamp_ns[DISPLACEMENT]
            os.kill(run.nodes["recorder"].pid, signal.SIGKILL)

    domain = new_domain_id()
    # chunk_period is wall time, the stamps lockstep's: lockstep runs at up to 2,600 steps/s
    # (measured), so the default 0.5 s chunk can hold 1.3 s of samples, past the 1 s bound. A
    # kill in the middle of a chunk's write loses that chunk too (recovery drops the cut-off
    # one): two 0.2 s chunks hold up to 1.04 s (1.029 s lost, measured); two of 0.1 s hold
    # at most 0.52 s
    params = tmp_path / "recorder.yaml"
    params.write_text("recorder:\n  ros__parameters:\n    chunk_period: 0.1\n")
    options = SweepOptions(params_file=params)
    run = Run(spec, tmp_path / "bag", tmp_path, domain, options, {}, kill_halfway)
    monitor = RunMonitor(domain)
    monitor_box.append(monitor)
    try:
        with pytest.raises(RunFailedError, match="recorder exited with status -9"):
            run.execute(monitor)
    finally:
        run.stop_all()
        monitor.close()
    with pytest.raises(BagNotClosedError, match="recover_bag"):
        check_bag(tmp_path / "bag")
    assert metrics_main([str(tmp_path / "bag")]) == 1
    assert recover_main([str(tmp_path / "bag")]) == 0
    recovered = tmp_path / "bag_recovered"
    by_rosbags, by_mcap = counts_by_reader(recovered)
    assert by_rosbags == by_mcap
    contents = read_bag(recovered, {DISPLACEMENT: ("header.stamp.sec", "header.stamp.nanosec")})
    fields = contents.fields[DISPLACEMENT]
    stamps = fields["header.stamp.sec"] * 1_000_000_000 + fields["header.stamp.nanosec"]
    unique = sorted(set(stamps.tolist()))  # a lockstep re-send repeats a stamp
    assert unique == [k * 1_000_000 for k in range(len(unique))]  # from 0, without a gap
    lost = (killed["stamp"] - int(stamps[-1])) * 1e-9
    assert lost <= 1.0
    assert node_parameters(contents)["pbsmc_controller"]["kp"] == DEFAULT_PBSMC_GAINS.kp
    report.append(
        f"recorder kill -9 just after it reported {killed['stamp'] * 1e-9:.3f} s of samples: "
        f"recovered {by_rosbags[DISPLACEMENT]} displacement samples, 0 to "
        f"{int(stamps[-1]) * 1e-9:.3f} s without a gap"
    )


def start_recorder(tmp_path: Path, domain: int, **parameters: object) -> NodeProcess:
    """A recorder on ``domain`` reporting its status every 0.1 s, logging to recorder.log."""
    return NodeProcess(
        "dea_controller",
        "recorder",
        {"status_period": 0.1, **parameters},
        log_path=tmp_path / "recorder.log",
        env=env_for(domain),
    )


@pytest.mark.parametrize("signum", [signal.SIGINT, signal.SIGTERM])
def test_sigint_and_sigterm_close_the_bag(tmp_path: Path, signum: int) -> None:
    """A signalled recorder exits 0 and leaves metadata.yaml: a finished, readable bag."""
    domain = new_domain_id()
    bag = tmp_path / "bag"
    monitor = RunMonitor(domain)
    recorder = start_recorder(tmp_path, domain, output=str(bag))
    try:
        assert monitor.wait_for_status(lambda s: s.reports > 0, 30.0), recorder.output()
        os.kill(recorder.pid, signum)
        assert recorder.wait(15.0) == 0, recorder.output()
    finally:
        recorder.stop()
        monitor.close()
    check_bag(bag)
    info = yaml.safe_load((bag / "metadata.yaml").read_text())["rosbag2_bagfile_information"]
    assert {t["topic_metadata"]["name"] for t in info["topics_with_message_count"]} >= {
        "/dea/displacement",
        "/dea/controller_state",
    }


def thread_nice_values(pid: int) -> dict[int, int]:
    """The nice value of each of a process's threads, by thread id (from /proc)."""
    values = {}
    for task in Path(f"/proc/{pid}/task").iterdir():
        fields = (task / "stat").read_text().rpartition(")")[2].split()
        values[int(task.name)] = int(fields[16])  # stat's 19th field (the 3rd is fields[0])
    return values


def test_niceness_lowers_the_message_thread_only(tmp_path: Path) -> None:
    """With niceness 19, the thread that takes the messages runs at nice 19 and the recorder's
    main thread (its timers, status and parameter reads) keeps the process's nice value: a
    niced main thread beside CPU hogs may not read the nodes' parameters before a short run
    ends."""
    ours = os.getpriority(os.PRIO_PROCESS, 0)
    # A test process at nice 19 already (suites may be run so) leaves no higher nice value for
    # the message thread: the recorder is then started from nice 10, which needs CAP_SYS_NICE
    # (root); the nice value is the calling thread's on Linux, and a child takes it from the
    # thread that starts it.
    base = min(ours, 10)
    if base != ours:
        try:
            os.setpriority(os.PRIO_PROCESS, 0, base)
        except PermissionError:
            pytest.fail(f"run at nice {ours}, this test needs CAP_SYS_NICE to start below it")
    domain = new_domain_id()
    monitor = RunMonitor(domain)
    try:
        recorder = start_recorder(tmp_path, domain, output=str(tmp_path / "bag"), niceness=19)
    finally:
        os.setpriority(os.PRIO_PROCESS, 0, ours)
    try:
        assert monitor.wait_for_status(lambda s: s.reports > 0, 30.0), recorder.output()
        nice = thread_nice_values(recorder.pid)
    finally:
        recorder.stop()
        monitor.close()
    assert nice[recorder.pid] == base, nice
    assert 19 in nice.values(), nice


def test_a_parameter_read_left_unanswered_is_asked_again(tmp_path: Path) -> None:
    """A node that never answers the recorder's first parameter request (as when the answer is
    lost: the service may answer before its response writer has matched the recorder's reader)
    is asked again: its parameters reach the status and the bag, and the log says it asked again.
    Asked only once, a lost answer would keep that node's parameters out of the bag for good."""
    domain = new_domain_id()
    server = ParameterServer(domain, held=1)
    monitor = RunMonitor(domain)
    bag = tmp_path / "bag"
    recorder = start_recorder(tmp_path, domain, output=str(bag))
    try:
        status = monitor.wait_for_status(lambda s: server.NAME in s.parameters, 30.0)
        assert status is not None, recorder.output()
        requests = server.list_requests
    finally:
        recorder.stop()
        monitor.close()
        server.close()
    assert requests >= 2
    assert node_parameters(read_bag(bag, {}))[server.NAME] == {"gain": 2.5}
    assert f"/{server.NAME} has not answered a parameter read" in recorder.output()


SILENT_SERVER = Path(__file__).with_name("parameter_server.py")  # a script: a process of its own
LEASE = 2  # s: the silent server's DDS lease (Fast DDS's default, 20 s, is a wait of its own)


def short_lease_profile(folder: Path) -> dict[str, str]:
    """The suite's Fast DDS profile with a lease of LEASE s, as a process's environment."""
    suite_profile = {**os.environ, **middleware_environment()}[FASTDDS_PROFILE_VARIABLE]
    text = Path(suite_profile).read_text(encoding="utf-8")
    lease = f"<leaseDuration><sec>{LEASE}</sec><nanosec>0</nanosec></leaseDuration>"
    assert text.count("<discovery_config>") == 1
    profile = folder / "short_lease.xml"
    profile.write_text(text.replace("<discovery_config>", "<discovery_config>" + lease))
    return {FASTDDS_PROFILE_VARIABLE: str(profile)}


def test_a_node_that_dies_before_answering_is_logged_and_recording_goes_on(
    tmp_path: Path,
) -> None:
    """A peer process that holds every parameter request and is then killed (SIGKILL): the
    recorder logs that it left before its parameters were read, keeps recording and reporting,
    and closes a bag without its parameters."""
    domain = new_domain_id()
    monitor = RunMonitor(domain)
    bag = tmp_path / "bag"
    server = subprocess.Popen(
        [sys.executable, str(SILENT_SERVER), str(domain)],
        stdout=subprocess.PIPE,
        text=True,
        env={**os.environ, **short_lease_profile(tmp_path), **env_for(domain)},
    )
    recorder = start_recorder(tmp_path, domain, output=str(bag))
    try:
        assert server.stdout is not None
        assert server.stdout.readline().startswith("list request"), recorder.output()
        server.kill()
        server.wait(timeout=10)
        left = f"/{ParameterServer.NAME} left before its parameters were read"
        # DDS drops a killed participant once its lease (LEASE s) runs out
        deadline = time.monotonic() + 60.0
        while left not in recorder.output():  # the log is a file: nothing to wait on but it
            assert time.monotonic() < deadline, recorder.output()
            time.sleep(0.05)
        reports = monitor.status.reports
        assert monitor.wait_for_status(lambda s: s.reports > reports, 10.0), recorder.output()
        recorder.interrupt()
        code = recorder.wait(15.0)
    finally:
        server.kill()
        recorder.stop()
        monitor.close()
    assert code == 0, recorder.output()
    assert ParameterServer.NAME not in node_parameters(read_bag(bag, {}))


@contextmanager
def small_disk(path: Path, size: str) -> Iterator[Path]:
    """A tmpfs of ``size`` (mount's syntax, e.g. 3m) mounted at ``path``: a disk that fills."""
    path.mkdir()
    mounted = subprocess.run(
        ["mount", "-t", "tmpfs", "-o", f"size={size}", "tmpfs", str(path)],
        capture_output=True,
        text=True,
        check=False,
    )
    if mounted.returncode != 0:
        pytest.skip(f"a full disk needs a tmpfs, and mount is not permitted here: {mounted.stderr}")
    try:
        yield path
    finally:
        subprocess.run(["umount", str(path)], check=True)


class DiagnosticsErrors(BackgroundNode):
    """Every ERROR status the recorder publishes on /diagnostics."""

    def __init__(self, domain_id: int) -> None:
        self.statuses: list[DiagnosticStatus] = []
        super().__init__("diagnostics_errors", domain_id, parameter_services=False)
        self.node.create_subscription(DiagnosticArray, DIAGNOSTICS_TOPIC, self._on_array, 10)

    def _on_array(self, array: DiagnosticArray) -> None:
        self.statuses += [
            s for s in array.status if s.name == STATUS_NAME and s.level == DiagnosticStatus.ERROR
        ]


def closed_counts(run: Run) -> dict[str, int]:
    """Messages per topic in the closed bag, as the recorder's stats file says; none lost."""
    stats = node_stats(run.node_stats["recorder"])
    assert stats["lost"] == {}, stats
    return {str(t): int(n) for t, n in stats["written"].items()}


def fill(disk: Path) -> int:
    """Write a file on ``disk`` until it is full (another writer taking the room); its size."""
    block = b"\0" * 65536
    written = 0
    with (disk / "filler").open("wb", buffering=0) as filler:
        while True:
            try:
                written += filler.write(block)
            except OSError:
                return written


@pytest.mark.parametrize(("filled_by", "size"), [("the recorder", "3m"), ("another writer", "16m")])
def test_a_full_disk_stops_the_recorder_with_a_closed_bag_holding_every_message(
    tmp_path: Path, report: list[str], filled_by: str, size: str
) -> None:
    """A lockstep loop recorded onto a small tmpfs until it is full (the recorder filling it,
    or another writer once 2 s of samples are recorded): the recorder exits 1 naming the
    reason, also on /diagnostics; its bag has metadata.yaml and no reserve left, and both
    readers count what the recorder says it wrote, none lost."""
    spec = RunSpec("pbsmc", "sine", 1.0, 600.0)  # far longer than the disk lasts
    domain = new_domain_id()
    with small_disk(tmp_path / "disk", size) as disk:
        bag = disk / "bag"
        filled: list[int] = []

        def fill_once_running(fraction: float) -> None:
            if filled_by == "another writer" and fraction >= 2.0 / spec.duration and not filled:
                filled.append(fill(disk))

        run = Run(spec, bag, tmp_path, domain, SweepOptions(), {}, fill_once_running)
        monitor = RunMonitor(domain)
        errors = DiagnosticsErrors(domain)
        try:
            with pytest.raises(RunFailedError, match="recorder exited with status 1"):
                run.execute(monitor)
        finally:
            run.stop_all()
            monitor.close()
            errors.close()
        log = run.nodes["recorder"].output()
        assert "No space left on device" in log
        assert "[FATAL]" in log
        written = closed_counts(run)
        (error,) = errors.statuses
        assert "No space left on device" in error.message
        assert {
            v.key.removeprefix(MESSAGES_KEY): int(v.value)
            for v in error.values
            if v.key.startswith(MESSAGES_KEY)
        } == written
        assert (bag / "metadata.yaml").is_file()
        assert not (bag / RESERVE_FILE).exists()
        check_bag(bag)
        by_rosbags, by_mcap = counts_by_reader(bag)
        assert by_rosbags == by_mcap == {t: n for t, n in written.items() if n}
        assert "lost" not in log
        assert written[DISPLACEMENT] > 1000
        bag_size = sum(f.stat().st_size for f in bag.iterdir())
        assert bool(filled) == (filled_by == "another writer")
    report.append(
        f"recorder on a {size} tmpfs filled by {filled_by}: exit 1 (No space left on device), "
        f"closed bag of {bag_size / 2**20:.2f} MiB holding all {sum(written.values())} "
        "messages it received"
    )


def test_a_file_size_limit_stops_the_recorder_with_a_closed_bag_holding_every_message(
    tmp_path: Path, report: list[str]
) -> None:
    """RLIMIT_FSIZE set on the running recorder, 4 MiB above its MCAP file's size (a full disk
    for that file alone, which the reserve cannot help): the recorder stops while the file still
    has room under the limit to close, exits 1 naming the reason, and its closed bag, within the
    limit, holds what its log says it wrote, none lost, by both readers."""
    spec = RunSpec("pbsmc", "sine", 1.0, 600.0)
    domain = new_domain_id()
    bag = tmp_path / "bag"
    limit: dict[str, int] = {}

    def limit_once_running(fraction: float) -> None:
        if fraction > 0.0 and not limit:
            limit["bytes"] = next(bag.glob("*.mcap")).stat().st_size + 4 * 2**20
            pid = run.nodes["recorder"].pid
            resource.prlimit(pid, resource.RLIMIT_FSIZE, (limit["bytes"], limit["bytes"]))

    run = Run(spec, bag, tmp_path, domain, SweepOptions(), {}, limit_once_running)
    monitor = RunMonitor(domain)
    try:
        with pytest.raises(RunFailedError, match="recorder exited with status 1"):
            run.execute(monitor)
    finally:
        run.stop_all()
        monitor.close()
    log = run.nodes["recorder"].output()
    assert "File too large" in log
    assert "RLIMIT_FSIZE" in log
    assert "lost" not in log
    written = closed_counts(run)
    assert (bag / "metadata.yaml").is_file()
    assert not (bag / RESERVE_FILE).exists()
    size = next(bag.glob("*.mcap")).stat().st_size
    assert size <= limit["bytes"]
    by_rosbags, by_mcap = counts_by_reader(bag)
    assert by_rosbags == by_mcap == {t: n for t, n in written.items() if n}
    assert written[DISPLACEMENT] > 1000
    report.append(
        f"recorder at a {limit['bytes'] / 2**20:.2f} MiB file-size limit: exit 1 (File too "
        f"large), closed bag of {size / 2**20:.2f} MiB holding all {sum(written.values())} "
        "messages it received"
    )


def test_a_disk_without_room_for_the_reserve_is_refused_at_start(tmp_path: Path) -> None:
    """A disk too small to be sure the bag can be closed: exit 2 with the reason, no bag left."""
    with small_disk(tmp_path / "disk", "1m") as disk:
        recorder = NodeProcess(
            "dea_controller",
            "recorder",
            {"output": str(disk / "bag")},
            log_path=tmp_path / "recorder.log",
            env=env_for(new_domain_id()),
        )
        try:
            assert recorder.wait(30.0) == 2, recorder.output()
        finally:
            recorder.stop()
        assert "No space left on device" in recorder.output()
        assert "free to be sure it can be closed" in recorder.output()
        assert not (disk / "bag").exists()


# The recorder's entry point with BagWriter.write raising a RuntimeError (a bug, not a write
# error) at its FAIL_AT-th call. argv: FAIL_AT, then the node's --ros-args.
FAULTY_RECORDER = """
import sys
from dea_controller.recording import bag_writer, recorder_node
fail_at = int(sys.argv.pop(1))
original = bag_writer.BagWriter.write
calls = 0
def write(self, *args, **kwargs):
    global calls
    calls += 1
    if calls == fail_at:
        raise RuntimeError("injected fault in BagWriter.write")
    return original(self, *args, **kwargs)
bag_writer.BagWriter.write = write
sys.exit(recorder_node.main())
"""


@pytest.mark.parametrize("message_executor", ["events", "single_threaded"])
def test_an_exception_taking_messages_ends_the_recording_with_a_closed_bag(
    tmp_path: Path, message_executor: str
) -> None:
    """A bug in the message thread (a RuntimeError at the 200th write) is no silent death: the
    process exits 1 naming it, and the bag is closed with the 199 messages written before."""
    domain = new_domain_id()
    bag = tmp_path / "bag"
    params = {"output": str(bag), "status_period": 0.1, "message_executor": message_executor}
    log = (tmp_path / "recorder.log").open("wb")
    recorder = subprocess.Popen(
        [sys.executable, "-c", FAULTY_RECORDER, "200", *ros_arguments(params)],
        stdout=log,
        stderr=subprocess.STDOUT,
        env={**os.environ, **env_for(domain)},
    )
    monitor = RunMonitor(domain)
    publisher = BackgroundNode("displacement_source", domain, parameter_services=False)
    try:
        out = publisher.node.create_publisher(Displacement, DISPLACEMENT, LOOP_QOS)
        assert monitor.wait_for_status(lambda s: s.publishers.get(DISPLACEMENT, 0) > 0, 30.0)
        for k in range(300):
            msg = Displacement()
            set_stamp(msg.header.stamp, k * 1_000_000)
            out.publish(msg)
        status = recorder.wait(timeout=30.0)
    finally:
        if recorder.poll() is None:
            recorder.kill()
        recorder.wait()
        log.close()
        publisher.close()
        monitor.close()
    output = (tmp_path / "recorder.log").read_text()
    assert status == 1, output
    assert "[FATAL] the message thread stopped: RuntimeError: injected fault" in output
    check_bag(bag)
    by_rosbags, by_mcap = counts_by_reader(bag)
    assert by_rosbags == by_mcap == {DISPLACEMENT: 199}
