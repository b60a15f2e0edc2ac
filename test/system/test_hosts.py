"""The suite across hosts: three network namespaces joined by a virtual switch stand for the
rig's PC (emulator and driver), the controller's and the workstation (the sweep, the recorder
and the monitor). DDS finds its peers over the links (discovery range SUBNET, static peers) and
carries every message over UDP (no shared memory, which would bypass the links); the run is
recorded on the third host with nothing lost.

Needs root (``ip netns``); skipped otherwise. Delay and loss on the links are left out: this
kernel has no netem qdisc, and a shaper written here would measure itself.
"""

from __future__ import annotations

import json
import os
import shutil
import subprocess
from collections.abc import Iterator
from contextlib import contextmanager
from pathlib import Path
from typing import Any

import pytest

from dea_controller.experiments.processes import find_executable, find_share

HOSTS = ("rig", "ctl", "rec")  # the rig's PC, the controller's, the workstation
SUBNET = "10.77.0"  # inside the namespaces only: no other session sees it
# bytes of socket buffer per UDP socket (net.core.rmem_max bounds it): a second of the loop's
# traffic, for a reader descheduled while it comes in
SOCKET_BUFFER = 4 * 1024 * 1024
DRIVER_PORT = 23456  # the driver's UDP port on the rig's host (its own network stack)


def ip(*args: str) -> None:
    subprocess.run(["ip", *args], check=True, capture_output=True, text=True)


def can_make_namespaces() -> str | None:
    """Why network namespaces cannot be made here, or None."""
    if shutil.which("ip") is None:
        return "no ip(8)"
    probe = f"deaprobe{os.getpid()}"
    made = subprocess.run(["ip", "netns", "add", probe], capture_output=True, text=True)
    if made.returncode != 0:
        return f"ip netns add: {made.stderr.strip()} (needs root)"
    subprocess.run(["ip", "netns", "del", probe], capture_output=True, check=False)
    return None


@contextmanager
def three_hosts() -> Iterator[dict[str, tuple[str, str]]]:
    """host -> (namespace, address): three namespaces on one virtual switch, torn down after."""
    tag = f"dea{os.getpid() % 100000}"
    switch = f"{tag}sw"
    hosts = {h: (f"{tag}{h}", f"{SUBNET}.{i + 1}") for i, h in enumerate(HOSTS)}
    made: list[str] = []
    try:
        for ns in (switch, *(ns for ns, _ in hosts.values())):
            ip("netns", "add", ns)
            made.append(ns)
        ip("-n", switch, "link", "add", "br0", "type", "bridge")
        ip("-n", switch, "link", "set", "br0", "up")
        for host, (ns, address) in hosts.items():
            port = f"p{host}"
            ip(
                "-n",
                switch,
                "link",
                "add",
                port,
                "type",
                "veth",
                "peer",
                "name",
                "eth0",
                "netns",
                ns,
            )
            ip("-n", switch, "link", "set", port, "master", "br0", "up")
            ip("-n", ns, "addr", "add", f"{address}/24", "dev", "eth0")
            ip("-n", ns, "link", "set", "eth0", "up", "multicast", "on")
            ip("-n", ns, "link", "set", "lo", "up")
            ip("-n", ns, "route", "add", "224.0.0.0/4", "dev", "eth0")  # DDS discovery
        yield hosts
    finally:
        for ns in reversed(made):
            subprocess.run(["ip", "netns", "del", ns], capture_output=True, check=False)


def udp_only_profile(path: Path) -> Path:
    """The suite's Fast DDS profile with UDPv4 as the only transport (no shared memory)."""
    installed = (find_share("dea_interfaces") / "config" / "fastdds_profile.xml").read_text()
    descriptor = (
        "<transport_descriptors><transport_descriptor><transport_id>udp</transport_id>"
        f"<type>UDPv4</type><sendBufferSize>{SOCKET_BUFFER}</sendBufferSize>"
        f"<receiveBufferSize>{SOCKET_BUFFER}</receiveBufferSize>"
        "</transport_descriptor></transport_descriptors>"
    )
    transports = (
        "<userTransports><transport_id>udp</transport_id></userTransports>"
        "<useBuiltinTransports>false</useBuiltinTransports>"
    )
    text = installed.replace("<profiles>", "<profiles>" + descriptor, 1)
    text = text.replace("<rtps>", "<rtps>" + transports, 1)
    path.write_text(text)
    return path


def in_namespace(ns: str) -> list[str]:
    return ["ip", "netns", "exec", ns]


@pytest.mark.parametrize(
    "controller_host", ["ctl", "rig"], ids=["controller-one-hop", "recorder-only-remote"]
)
def test_the_loop_across_hosts_is_recorded_on_a_third_with_nothing_lost(
    tmp_path: Path, controller_host: str, report: list[str]
) -> None:
    """Rig host: emulator and driver. The reference and PBSMC on ``controller_host`` (another
    host: the loop crosses a link; the rig's: only the recording does). The sweep, recorder and
    monitor on the workstation. One realtime run at 1 Hz: it is measured, its bag holds every
    message published, and the monitor's live figures agree with the bag's."""
    reason = can_make_namespaces()
    if reason is not None:
        pytest.skip(reason)
    with three_hosts() as hosts:
        peers = ";".join(address for _, address in hosts.values())
        env = {
            **os.environ,
            "FASTRTPS_DEFAULT_PROFILES_FILE": str(udp_only_profile(tmp_path / "udp.xml")),
            "ROS_AUTOMATIC_DISCOVERY_RANGE": "SUBNET",
            "ROS_STATIC_PEERS": peers,
            "ROS_DOMAIN_ID": "0",
        }
        rig, _ = hosts["rig"]
        device = subprocess.Popen(
            [
                *in_namespace(rig),
                str(find_executable("dea_hardware", "device_emulator")),
                *("udp", "--bind", "127.0.0.1:0", "--host", f"127.0.0.1:{DRIVER_PORT}"),
                *("--realtime-priority", "60"),
            ],
            stdout=subprocess.PIPE,
            stderr=subprocess.STDOUT,
            text=True,
            env=env,
        )
        try:
            assert device.stdout is not None
            ready = device.stdout.readline().split()
            assert len(ready) == 2, ready
            host, _, port = ready[1].rpartition(":")
            params = tmp_path / "rig.yaml"
            params.write_text(
                "hardware_driver:\n  ros__parameters:\n"
                f"    backend: udp\n    udp.local_port: {DRIVER_PORT}\n"
                f"    udp.device_address: '{host}'\n    udp.device_port: {port}\n"
            )
            controller_ns, _ = hosts[controller_host]
            out = tmp_path / "sweep"
            launch = {
                "hardware_driver": rig,
                "reference_generator": controller_ns,
                "pbsmc_controller": controller_ns,
            }
            done = subprocess.run(
                [
                    *in_namespace(hosts["rec"][0]),
                    str(find_executable("dea_controller", "sweep")),
                    *("--plant", "hardware", "--controllers", "pbsmc", "--frequencies", "1"),
                    *("--realtime-priority", "50", "--monitor", "--params-file", str(params)),
                    *("--output", str(out), "--domain-base", "0"),
                    *(f"--on={exe}=ip netns exec {ns}" for exe, ns in launch.items()),
                ],
                capture_output=True,
                text=True,
                timeout=300,
                env=env,
                check=False,
            )
        finally:
            device.terminate()
            device.communicate(timeout=10)
    output = done.stdout + done.stderr
    summary = json.loads((out / "summary.json").read_text())
    (run,) = summary["runs"]
    assert run["error"] is None, output
    assert run["e_m"] is not None, output
    assert run["published"] == run["written"], output
    assert run["live_e_m"] == pytest.approx(run["e_m"], rel=1e-9), output
    stats: dict[str, Any] = json.loads(
        (out / "logs" / f"{Path(run['bag']).name}_plant_stats.json").read_text()
    )
    where = "controller one hop from the driver" if controller_host == "ctl" else "recorder remote"
    report.append(
        f"across hosts ({where}): "
        f"{stats['within_period'] * 100:.1f}% of commands within one period, latency median "
        f"{stats['latency_median'] * 1e3:.2f} ms, p99 {stats['latency_p99'] * 1e3:.2f} ms; "
        f"e_m {run['e_m']:.2f} %, e_rms {run['e_rms']:.2f} %; bag complete "
        f"({sum(run['written'].values())} messages)"
    )
