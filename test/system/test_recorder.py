"""The recorder on a real loop: nothing dropped, the run described, kill -9 and SIGTERM."""

from __future__ import annotations

import os
import signal
from pathlib import Path

import pytest
import yaml
from mcap.reader import make_reader
from mcap_ros2.decoder import DecoderFactory
from rosbags.highlevel import AnyReader

from dea_controller.bag_cli import metrics_main, recover_main
from dea_controller.bag_metrics import DISPLACEMENT
from dea_controller.bag_reader import BagNotClosedError, check_bag, node_parameters, read_bag
from dea_controller.processes import NodeProcess
from dea_controller.run_monitor import RunMonitor
from dea_controller.sweep import Run, RunFailedError, SweepOptions, run_sweep
from dea_controller.sweep_plan import RunSpec

from .harness import env_for, new_domain_id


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


def test_every_published_message_is_in_the_bag_with_the_run_description(
    tmp_path: Path, report: list[str]
) -> None:
    """PBSMC at 1 Hz, 3 s lockstep: per topic, what the nodes published = what the bag holds.

    Both readers count the same; the bag carries every node's parameters, the controller type
    and the git commit, and the QoS its publishers offer.
    """
    spec = RunSpec("pbsmc", "sine", 1.0, 3.0)
    (result,) = run_sweep([spec], tmp_path, SweepOptions(), domain_base=new_domain_id())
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
    assert params["pbsmc_controller"]["kp"] == 65.0
    info = yaml.safe_load((bag / "metadata.yaml").read_text())["rosbag2_bagfile_information"]
    offered = {
        t["topic_metadata"]["name"]: t["topic_metadata"]["offered_qos_profiles"]
        for t in info["topics_with_message_count"]
    }
    assert offered["/dea/reference"][0]["durability"] == "transient_local"
    assert offered["/dea/displacement"][0]["depth"] == 1000
    report.append(
        f"recorder, lockstep 1 kHz: published = written = {result.written}; "
        f"run {result.wall_time:.1f} s"
    )


def test_kill_9_of_the_recorder_leaves_all_but_its_last_chunk(
    tmp_path: Path, report: list[str]
) -> None:
    """kill -9 mid-run: the run fails naming the recorder; the bag is refused with the way out;
    recover_bag brings back every sample from 0 s on, without a gap, to within 1 s of the last
    stamp the recorder reported before the kill."""
    spec = RunSpec("pbsmc", "sine", 1.0, 8.0)
    killed: dict[str, int] = {}
    monitor_box: list[RunMonitor] = []

    def kill_halfway(fraction: float) -> None:
        if fraction >= 0.5 and not killed:
            status = monitor_box[0].status
            killed["stamp"] = status.last_stamp_ns[DISPLACEMENT]
            os.kill(run.nodes["recorder"].pid, signal.SIGKILL)

    domain = new_domain_id()
    run = Run(spec, tmp_path / "bag", tmp_path, domain, SweepOptions(), {}, kill_halfway)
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
    assert node_parameters(contents)["pbsmc_controller"]["kp"] == 65.0
    report.append(
        f"recorder kill -9 just after it reported {killed['stamp'] * 1e-9:.3f} s of samples: "
        f"recovered {by_rosbags[DISPLACEMENT]} displacement samples, 0 to "
        f"{int(stamps[-1]) * 1e-9:.3f} s without a gap"
    )


@pytest.mark.parametrize("signum", [signal.SIGINT, signal.SIGTERM])
def test_sigint_and_sigterm_close_the_bag(tmp_path: Path, signum: int) -> None:
    """A signalled recorder exits 0 and leaves metadata.yaml: a finished, readable bag."""
    domain = new_domain_id()
    bag = tmp_path / "bag"
    monitor = RunMonitor(domain)
    recorder = NodeProcess(
        "dea_controller",
        "recorder",
        {"output": str(bag), "status_period": 0.1},
        log_path=tmp_path / "recorder.log",
        env=env_for(domain),
    )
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
