"""What the driver node reports on ``/diagnostics``: its values, level and message.

The node gathers the numbers (each under the lock of its writer); this module turns them into
one ``DiagnosticStatus``.
"""

from __future__ import annotations

import time
from collections.abc import Mapping
from dataclasses import dataclass

from diagnostic_msgs.msg import DiagnosticArray, DiagnosticStatus, KeyValue
from rclpy.time import Time

from dea_hardware.driver import DriverCounts, DriverSnapshot
from dea_hardware.safety import Fault, SafetyLayer
from dea_interfaces.command_freshness import DROP_REASONS, CommandVerdict

DIAGNOSTICS_TOPIC = "/diagnostics"
# faults that are the normal state of an idle loop (no controller yet), not an alarm
_IDLE = Fault.COMMAND_TIMEOUT


def fault_names(faults: Fault) -> str:
    """``A|B`` for a set of faults, ``none`` for none."""
    names = [f.name for f in Fault if f and f in faults and f.name]
    return "|".join(names) if names else "none"


def closed_snapshot(safety: SafetyLayer) -> DriverSnapshot:
    """The counters with no link open: the safety layer's alone (the executor's, no I/O)."""
    counts = safety.counts
    return DriverSnapshot(
        counts=DriverCounts(),
        faults=safety.faults(time.monotonic()),
        faults_raised=dict(counts.faults_raised),
        non_finite_commands=counts.non_finite_commands,
        clipped_commands=counts.clipped_commands,
        bad_samples=counts.bad_samples,
        applied_voltage=0.0,
        link_down=False,
        drops={},
    )


@dataclass(frozen=True)
class DriverReport:
    """One report's numbers besides the driver's snapshot."""

    state: str  # the lifecycle state
    link: str  # up, down or closed
    device: str
    sample_rate: float  # samples/s since the last report
    commands_accepted: int
    dropped_commands: Mapping[CommandVerdict, int]
    publish_dropped: int  # samples and voltages the stuck publisher's queue dropped
    internal_error: str | None


def status_values(report: DriverReport, snap: DriverSnapshot) -> dict[str, str]:
    """The report as ``/diagnostics`` key-value pairs."""
    counts, dropped_commands = snap.counts, report.dropped_commands
    return {
        "state": report.state,
        "link": report.link,
        "device": report.device,
        "sample_rate": f"{report.sample_rate:.1f}",
        "samples": str(counts.samples),
        "frames_sent": str(counts.frames_sent),
        "commands_accepted": str(report.commands_accepted),
        "commands_received": str(counts.commands_received),
        "commands_ignored": str(counts.commands_ignored),
        "commands_coalesced": str(counts.commands_coalesced),
        "dropped_commands": str(sum(dropped_commands.values())),
        **{
            f"dropped_commands {reason.value}": str(dropped_commands.get(reason, 0))
            for reason in DROP_REASONS
        },
        "link_errors": str(counts.link_errors),
        "publish_dropped": str(report.publish_dropped),
        "device_reboots": str(counts.device_reboots),
        "host_sessions_renewed": str(counts.host_sessions_renewed),
        "applied_voltage": f"{snap.applied_voltage:.1f}",
        "faults": fault_names(snap.faults),
        "internal_error": report.internal_error or "none",
        "non_finite_commands": str(snap.non_finite_commands),
        "clipped_commands": str(snap.clipped_commands),
        "bad_samples": str(snap.bad_samples),
        "dropped": str(sum(snap.drops.values())),
        **{f"dropped {reason.value}": str(n) for reason, n in snap.drops.items()},
        **{f"raised {name}": str(n) for name, n in snap.faults_raised.items()},
    }


def status_level(report: DriverReport, snap: DriverSnapshot) -> tuple[bytes, str]:
    """The report's level and message: the worst of what it shows."""
    faults, drops = snap.faults, snap.drops
    alarms = faults & ~_IDLE
    if Fault.INTERNAL_ERROR in faults:
        return (
            DiagnosticStatus.ERROR,
            f"0 V until ~/reset: internal error in {report.internal_error}",
        )
    if report.state == "active" and alarms:
        return DiagnosticStatus.ERROR, f"0 V: {fault_names(alarms)}"
    if report.link == "down":
        return DiagnosticStatus.ERROR, "device link down"
    if drops:
        return DiagnosticStatus.WARN, f"{sum(drops.values())} frames dropped"
    return DiagnosticStatus.OK, report.state


def status_array(
    name: str, hardware_id: str, level: bytes, message: str, values: Mapping[str, str], now: Time
) -> DiagnosticArray:
    """One status as the ``/diagnostics`` message."""
    status = DiagnosticStatus(
        level=level,
        name=name,
        message=message,
        hardware_id=hardware_id,
        values=[KeyValue(key=k, value=v) for k, v in values.items()],
    )
    array = DiagnosticArray()
    array.header.stamp = now.to_msg()
    array.status = [status]
    return array
